// Decode every EXT_meshopt_compression bufferView of GLB files with the npm
// meshoptimizer decoder (the reference for what three.js's MeshoptDecoder reads).
// usage: node tests/js/decode_glb.mjs OUTDIR FILE.glb [...]
// Writes OUTDIR/<i>_<view>.bin (decoded bytes, filters applied) and prints
// [{"path", "json": <glTF JSON>, "views": ["OUTDIR/<i>_<view>.bin", ...]}].
import { readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { MeshoptDecoder } from 'meshoptimizer';

await MeshoptDecoder.ready;
const [outDir, ...paths] = process.argv.slice(2);
const result = [];
paths.forEach((path, i) => {
  const buf = readFileSync(path);
  const dv = new DataView(buf.buffer, buf.byteOffset, buf.byteLength);
  if (dv.getUint32(0, true) !== 0x46546c67) throw new Error(`${path}: not a GLB`);
  const jsonLen = dv.getUint32(12, true);
  const json = JSON.parse(new TextDecoder().decode(buf.subarray(20, 20 + jsonLen)));
  const binStart = 20 + jsonLen + 8;
  const binLen = dv.getUint32(20 + jsonLen, true);
  const bin = buf.subarray(binStart, binStart + binLen);
  const views = json.bufferViews.map((bv, k) => {
    const ext = bv.extensions?.EXT_meshopt_compression;
    if (!ext) throw new Error(`${path}: bufferView ${k} is not meshopt-compressed`);
    if (ext.buffer !== 0) throw new Error(`${path}: compressed data outside the BIN chunk`);
    const src = bin.subarray(ext.byteOffset ?? 0, (ext.byteOffset ?? 0) + ext.byteLength);
    const target = new Uint8Array(ext.count * ext.byteStride);
    MeshoptDecoder.decodeGltfBuffer(target, ext.count, ext.byteStride, src, ext.mode, ext.filter ?? 'NONE');
    const file = join(outDir, `${i}_${k}.bin`);
    writeFileSync(file, target);
    return file;
  });
  result.push({ path, json, views });
});
process.stdout.write(JSON.stringify(result));
