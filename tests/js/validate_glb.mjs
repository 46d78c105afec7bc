// Validate GLB files with the Khronos glTF-Validator; print one JSON report.
// usage: node tests/js/validate_glb.mjs FILE.glb [...]
// Output: {"FILE": {"errors": n, "warnings": n, "messages": [{code, severity, message, pointer}]}}
import { readFileSync } from 'node:fs';
import validator from 'gltf-validator';

const out = {};
for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(path)), {
    maxIssues: 100,
    // meshopt payloads cannot be read by the validator; it says so (info), we decode them elsewhere.
    ignoredIssues: [],
  });
  out[path] = {
    errors: report.issues.numErrors,
    warnings: report.issues.numWarnings,
    messages: report.issues.messages.map((m) => ({
      code: m.code,
      severity: m.severity,
      message: m.message,
      pointer: m.pointer,
    })),
  };
}
process.stdout.write(JSON.stringify(out));
