// Validates glTF/GLB files with the Khronos glTF validator and prints one JSON summary per
// file: {"file", "errors", "warnings", "infos", "unused", "messages": [first few errors]}
// ("unused": how many UNUSED_OBJECT infos, objects nothing refers to).
// Exit status 1 if any file has errors. Usage: node validate.mjs FILE...
import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

let failed = false;
for (const file of process.argv.slice(2)) {
  const bytes = new Uint8Array(await readFile(file));
  const dir = path.dirname(file);
  const report = await validator.validateBytes(bytes, {
    uri: file,
    externalResourceFunction: (uri) =>
      readFile(path.join(dir, decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  const issues = report.issues;
  const errors = issues.messages.filter((m) => m.severity === 0);
  console.log(
    JSON.stringify({
      file,
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      unused: issues.messages.filter((m) => m.code === "UNUSED_OBJECT").length,
      messages: issues.messages.filter((m) => m.severity <= 1).slice(0, 8).map((m) => `${m.severity === 0 ? "error" : "warning"} ${m.code} ${m.pointer ?? ""}: ${m.message}`),
    }),
  );
  if (issues.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
