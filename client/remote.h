// The remote commands: `submit`, `watch`, `fetch`, `cancel`, `jobs` talk to lodsmith-server.
#pragma once

#include <string>

#include "client/sweep_command.h"

namespace lodsmith {

struct RemoteFlags {
  std::string server;  // host:port; default $LODSMITH_SERVER, else 127.0.0.1:50051
  std::string token;   // bearer token; default $LODSMITH_TOKEN
  std::string tls_ca;  // PEM CA bundle: TLS on
  bool tls = false;    // TLS with the system's roots
  bool json = false;   // events / jobs as JSON lines
};

struct SubmitFlags {
  bool detach = false;      // print the job id and return once submitted
  bool recompute = false;   // run even when a finished job has the same asset and spec
  std::string request_id;   // default: a fresh random id (reused on retries)
  double retry_busy = 0;    // seconds to keep asking a busy server (queue full, job limit) to take the job
};

int RunSubmit(const SweepFlags& sweep, const ExportOptions& export_flags, const RemoteFlags& remote, const SubmitFlags& submit);
int RunWatch(const RemoteFlags& remote, const std::string& job, uint64_t after);
int RunFetch(const RemoteFlags& remote, const std::string& job, const std::string& dir);
int RunCancel(const RemoteFlags& remote, const std::string& job);
int RunJobs(const RemoteFlags& remote, unsigned limit);

}  // namespace lodsmith
