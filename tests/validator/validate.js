#!/usr/bin/env node
// Usage: node validate.js FILE.glb [...]  -- prints one JSON line per file
// {file, errors, warnings, infos, messages[]} and exits 1 if any file has errors.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function validate(file) {
  const data = new Uint8Array(fs.readFileSync(file));
  const dir = path.dirname(file);
  const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 50,
    externalResourceFunction: (uri) => new Promise((resolve, reject) => {
      const p = path.resolve(dir, decodeURIComponent(uri));
      if (!p.startsWith(path.resolve(dir) + path.sep)) return reject(new Error('outside bundle'));
      fs.readFile(p, (err, d) => err ? reject(err) : resolve(new Uint8Array(d)));
    }),
  });
  const i = report.issues;
  return { file, errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos,
           messages: i.messages.filter(m => m.severity <= 1).map(m => `${m.code}: ${m.message} (${m.pointer || ''})`) };
}

(async () => {
  let bad = 0;
  for (const f of process.argv.slice(2)) {
    try {
      const r = await validate(f);
      if (r.errors > 0) bad++;
      console.log(JSON.stringify(r));
    } catch (e) {
      bad++;
      console.log(JSON.stringify({ file: f, errors: 1, messages: [String(e)] }));
    }
  }
  process.exit(bad ? 1 : 0);
})();
