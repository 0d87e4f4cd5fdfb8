// Validate glTF/GLB files with the Khronos glTF-Validator (npm package
// `gltf-validator`) and print a short report per file.
//
// usage: node scripts/validate_glb.mjs --modules DIR/node_modules [--json OUT] FILE...
//
// `--modules` is the node_modules folder that holds gltf-validator (the
// interop test installs it with `npm install --prefix $ART_INTEROP_DIR/node`);
// without it the package is resolved from this script's folder upwards.
// Exit status: 0 when every file has numErrors == 0, 1 when any has errors,
// 2 on bad usage or when the validator could not run.

import { createRequire } from "node:module";
import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const args = process.argv.slice(2);
let modules = null;
let jsonOut = null;
const files = [];
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--modules") modules = args[++i];
  else if (args[i] === "--json") jsonOut = args[++i];
  else files.push(args[i]);
}
if (files.length === 0) {
  console.error("usage: validate_glb.mjs --modules NODE_MODULES [--json OUT] FILE...");
  process.exit(2);
}

const base = modules
  ? path.join(path.resolve(modules), "_resolve.cjs")
  : fileURLToPath(import.meta.url);
let validator;
try {
  validator = createRequire(base)("gltf-validator");
} catch (e) {
  console.error(`cannot load gltf-validator (from ${modules ?? "script folder"}): ${e.message}`);
  process.exit(2);
}

const reports = {};
let failed = false;
for (const file of files) {
  const full = path.resolve(file);
  let report;
  try {
    const bytes = new Uint8Array(fs.readFileSync(full));
    report = await validator.validateBytes(bytes, {
      uri: path.basename(full),
      maxIssues: 200,
      externalResourceFunction: (uri) =>
        new Promise((resolve, reject) => {
          const p = path.resolve(path.dirname(full), decodeURIComponent(uri));
          fs.readFile(p, (err, data) => (err ? reject(err.toString()) : resolve(data)));
        }),
    });
  } catch (e) {
    console.error(`gltf-validator: ${file}: could not validate: ${e}`);
    process.exit(2);
  }
  reports[file] = report;
  const i = report.issues;
  const info = report.info || {};
  console.log(
    `gltf-validator ${report.validatorVersion}: ${file}: ` +
      `errors=${i.numErrors} warnings=${i.numWarnings} infos=${i.numInfos} hints=${i.numHints}` +
      (info.totalVertexCount !== undefined
        ? ` (vertices=${info.totalVertexCount} triangles=${info.totalTriangleCount}` +
          ` materials=${info.materialCount} animations=${info.animationCount})`
        : ""),
  );
  const sev = ["ERROR", "WARNING", "INFO", "HINT"];
  for (const m of i.messages) {
    console.log(`  ${sev[m.severity] ?? m.severity} ${m.code} at ${m.pointer ?? m.offset ?? "-"}: ${m.message}`);
  }
  if (i.numErrors > 0) failed = true;
}
if (jsonOut) fs.writeFileSync(jsonOut, JSON.stringify(reports, null, 2));
process.exit(failed ? 1 : 0);
