// Validates glTF/glb files with the Khronos glTF validator; prints each file's error and
// warning counts and every message of severity error; exits 1 when any file has an error.
// usage: node tools/gltf/validate.js FILE...
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function main(files) {
  let failed = false;
  for (const file of files) {
    const bytes = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(bytes, {
      uri: path.basename(file),
      maxIssues: 100,
    });
    const issues = report.issues;
    console.log(`${file}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, ` +
                `${issues.numInfos} infos`);
    for (const m of issues.messages) {
      if (m.severity === 0) console.log(`  error ${m.code}: ${m.message} (${m.pointer || ''})`);
      else if (m.severity === 1) console.log(`  warning ${m.code}: ${m.message}`);
    }
    if (issues.numErrors > 0) failed = true;
  }
  process.exit(failed ? 1 : 0);
}

main(process.argv.slice(2)).catch((e) => {
  console.error(e);
  process.exit(2);
});
