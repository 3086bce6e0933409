// Validate a .glb/.gltf with the Khronos glTF Validator and print the report as JSON.
// Usage: node validate_gltf.mjs FILE [VALIDATOR_DIR]
// VALIDATOR_DIR defaults to $GLTF_VALIDATOR_DIR, else <repo>/.node/node_modules/gltf-validator.
// Exit status: 0 when the report was printed, 2 on a usage or read error.
import { createRequire } from "node:module";
import { readFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const [file, dirArg] = process.argv.slice(2);
if (!file) {
  console.error("usage: node validate_gltf.mjs FILE [VALIDATOR_DIR]");
  process.exit(2);
}
const validatorDir = dirArg || process.env.GLTF_VALIDATOR_DIR ||
  path.resolve(here, "..", "..", ".node", "node_modules", "gltf-validator");
const validator = createRequire(import.meta.url)(validatorDir);

let bytes;
try {
  bytes = new Uint8Array(readFileSync(file));
} catch (err) {
  console.error(`cannot read ${file}: ${err.message}`);
  process.exit(2);
}
const fullPath = path.resolve(file);
try {
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: (uri) =>
      Promise.resolve(new Uint8Array(readFileSync(
        path.resolve(path.dirname(fullPath), decodeURIComponent(uri))))),
  });
  console.log(JSON.stringify(report, null, 1));
} catch (err) {
  console.error(`validator failed: ${err}`);
  process.exit(2);
}
