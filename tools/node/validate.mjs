// The Khronos glTF validator on one .glb or .gltf file: its report as JSON on stdout.
// Usage: node tools/node/validate.mjs FILE   (npm ci in tools/node first)
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

const file = process.argv[2];
if (!file) {
  process.stderr.write('usage: node validate.mjs FILE.glb|FILE.gltf\n');
  process.exit(2);
}
const folder = path.dirname(path.resolve(file));
const report = await validator.validateBytes(new Uint8Array(await readFile(file)), {
  uri: path.basename(file),
  maxIssues: 200,
  externalResourceFunction: async (uri) =>
    new Uint8Array(await readFile(path.resolve(folder, decodeURIComponent(uri)))),
});
process.stdout.write(JSON.stringify(report));
