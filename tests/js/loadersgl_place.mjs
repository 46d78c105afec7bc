// loaders.gl (Tiles3DLoader + Tileset3D, as a deck.gl app would use them) reads a
// built tileset in Node: every tile's content is loaded and decoded by
// loaders.gl itself (meshopt included), its POSITIONs are taken through the
// glTF node transform, the glTF y-up -> 3D Tiles z-up rotation and the tile's
// computedTransform (loaders.gl's, from the tileset), then to cartographic
// longitude, latitude, height with math.gl's WGS 84 ellipsoid.
// usage: node tests/js/loadersgl_place.mjs TILESET_DIR
// prints {"tiles": n, "vertices": [[lon, lat, h], ...] (every tile, every vertex)}
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { parse } from '@loaders.gl/core';
import { Tiles3DLoader } from '@loaders.gl/3d-tiles';
import { Tileset3D } from '@loaders.gl/tiles';
import { Ellipsoid } from '@math.gl/geospatial';
import { Matrix4, Vector3 } from '@math.gl/core';
import { MeshoptDecoder } from 'meshoptimizer';

await MeshoptDecoder.ready;
const dir = process.argv[2];
const json = await parse(readFileSync(join(dir, 'tileset.json')), Tiles3DLoader, { '3d-tiles': { isTileset: true } }, { url: join(dir, 'tileset.json'), baseUrl: dir });
const tileset = new Tileset3D(json, { loadTiles: false });
const out = [];
let count = 0;
const Y_UP_TO_Z_UP = new Matrix4().rotateX(Math.PI / 2);
const walk = async (tile) => {
  if (tile.contentUrl) {
    const buf = readFileSync(tile.contentUrl.startsWith('/') ? tile.contentUrl : join(dir, tile.contentUrl));
    const content = await parse(buf, Tiles3DLoader, { gltf: { decompressMeshes: true, postProcess: true }, '3d-tiles': { loadGLTF: true } });
    const gltf = content.gltf;
    const node = gltf.nodes.find((n) => n.mesh);
    const prim = node.mesh.primitives[0];
    const pos = prim.attributes.POSITION;
    const v = pos.value;
    const norm = pos.normalized ? 65535 : 1;
    const local = new Matrix4();
    if (node.translation) local.translate(node.translation);
    if (node.scale) local.scale(node.scale);
    const m = new Matrix4(tile.computedTransform).multiplyRight(Y_UP_TO_Z_UP).multiplyRight(local);
    const p = new Vector3();
    for (let i = 0; i < pos.count; i++) {
      p.set(v[3 * i] / norm, v[3 * i + 1] / norm, v[3 * i + 2] / norm).transform(m);
      out.push(Ellipsoid.WGS84.cartesianToCartographic(p, [0, 0, 0]));
    }
    count++;
  }
  for (const c of tile.children) await walk(c);
};
await walk(tileset.root);
process.stdout.write(JSON.stringify({ tiles: count, vertices: out }));
