// Shared main for the benchmarks: runs them with the console reporter, then prints one ratio line
// per registered (peer, ours) pair, so every side-by-side figure comes out of a single run.
// Use: LODSMITH_BENCH_RATIO("BM_Peer", "BM_Ours") at namespace scope, then LODSMITH_BENCH_MAIN().
#pragma once

#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace lodsmith::bench {

struct RatioPair {
  std::string peer, ours;
};

inline std::vector<RatioPair>& Ratios() {
  static std::vector<RatioPair> r;
  return r;
}

inline bool RegisterRatio(std::string peer, std::string ours) {
  Ratios().push_back({std::move(peer), std::move(ours)});
  return true;
}

// Console output as usual, plus the real time per iteration of each run (median when repeated).
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      if (r.error_occurred) continue;
      std::string name = r.run_name.function_name;
      if (!r.run_name.args.empty()) name += "/" + r.run_name.args;
      const bool aggregate = r.run_type == Run::RT_Aggregate;
      if (aggregate && r.aggregate_name != "median") continue;
      if (!aggregate && medians_.count(name)) continue;
      (aggregate ? medians_[name] : times_[name]) = r.GetAdjustedRealTime();
    }
  }
  void Finalize() override {
    ConsoleReporter::Finalize();
    for (const auto& [peer, ours] : Ratios()) {
      const double p = Time(peer), o = Time(ours);
      if (p > 0 && o > 0) std::printf("ratio %s / %s = %.2fx\n", peer.c_str(), ours.c_str(), p / o);
    }
  }

 private:
  double Time(const std::string& name) const {
    if (auto it = medians_.find(name); it != medians_.end()) return it->second;
    if (auto it = times_.find(name); it != times_.end()) return it->second;
    return 0;
  }
  std::map<std::string, double> times_, medians_;
};

}  // namespace lodsmith::bench

#define LODSMITH_BENCH_CONCAT2(a, b) a##b
#define LODSMITH_BENCH_CONCAT(a, b) LODSMITH_BENCH_CONCAT2(a, b)
#define LODSMITH_BENCH_RATIO(peer, ours) \
  static const bool LODSMITH_BENCH_CONCAT(lodsmith_ratio_, __LINE__) = ::lodsmith::bench::RegisterRatio(peer, ours)

#define LODSMITH_BENCH_MAIN()                                       \
  int main(int argc, char** argv) {                                 \
    benchmark::Initialize(&argc, argv);                             \
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1; \
    ::lodsmith::bench::RatioReporter reporter;                      \
    benchmark::RunSpecifiedBenchmarks(&reporter);                   \
    benchmark::Shutdown();                                          \
    return 0;                                                       \
  }
