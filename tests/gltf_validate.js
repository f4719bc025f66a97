// Khronos glTF-Validator over the .glb files named: one JSON line each (tests/test_red_team4.py).
const validator = require(process.env.GV || 'gltf-validator');
const fs = require('fs');
(async () => {
  for (const f of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(f)));
    const i = report.issues;
    console.log(JSON.stringify({file: f, errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos,
      messages: i.messages.filter(m => m.severity <= 1).map(m => m.code + ' ' + m.message).slice(0, 5)}));
  }
})();
