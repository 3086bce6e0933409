// Load a .glb or .fbx with three.js (GLTFLoader / FBXLoader under node, no browser) and print, as
// JSON, what a web client sees: node names, the skinned mesh, its CPU-skinned and morphed
// vertex positions in world space at rest (no clip applied) and at each requested clip time.
// Usage: node threejs_eval.mjs FILE [TIME ...]   (THREE_DIR: the folder holding node_modules/three)
// Exit status: 0 when the report was printed, 2 on a usage, read or parse error.
import { readFileSync } from "node:fs";
import path from "node:path";
import { pathToFileURL, fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const threeDir = process.env.THREE_DIR || path.resolve(here, "..", "..", ".node");
const mod = (p) => import(pathToFileURL(path.join(threeDir, "node_modules", "three", p)).href);
const THREE = await mod("build/three.module.js");

const [file, ...timeArgs] = process.argv.slice(2);
if (!file) {
  console.error("usage: node threejs_eval.mjs FILE [TIME ...]");
  process.exit(2);
}
const times = timeArgs.map(Number);
let bytes;
try {
  const buf = readFileSync(file);
  bytes = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
} catch (err) {
  console.error(`cannot read ${file}: ${err.message}`);
  process.exit(2);
}

async function load() {
  if (file.toLowerCase().endsWith(".fbx")) {
    const { FBXLoader } = await mod("examples/jsm/loaders/FBXLoader.js");
    const group = new FBXLoader().parse(bytes, "");
    return { root: group, clips: group.animations };
  }
  const { GLTFLoader } = await mod("examples/jsm/loaders/GLTFLoader.js");
  const gltf = await new Promise((resolve, reject) =>
    new GLTFLoader().parse(bytes, "", resolve, reject));
  return { root: gltf.scene, clips: gltf.animations };
}

function skinnedPositions(mesh) {
  const n = mesh.geometry.attributes.position.count;
  const out = new Array(3 * n);
  const v = new THREE.Vector3();
  for (let i = 0; i < n; i++) {
    mesh.getVertexPosition(i, v);  // morph targets, then the skin
    v.applyMatrix4(mesh.matrixWorld);
    out[3 * i] = v.x; out[3 * i + 1] = v.y; out[3 * i + 2] = v.z;
  }
  return out;
}

let loaded;
try {
  loaded = await load();
} catch (err) {
  console.error(`three.js could not load ${file}: ${err && err.message ? err.message : err}`);
  process.exit(2);
}
const { root, clips } = loaded;
const names = [];
const meshes = [];
root.traverse((o) => {
  names.push(o.name);
  if (o.isSkinnedMesh) meshes.push(o);
});
if (meshes.length !== 1) {
  console.error(`expected one skinned mesh, found ${meshes.length}`);
  process.exit(2);
}
const mesh = meshes[0];
root.updateMatrixWorld(true);
const report = {
  names,
  sanitized: Object.fromEntries(["wrist.R", "MANO_mesh.R", "index1.L"].map(
    (s) => [s, THREE.PropertyBinding.sanitizeNodeName(s)])),
  mesh: {
    name: mesh.name,
    vertexCount: mesh.geometry.attributes.position.count,
    indexed: mesh.geometry.index !== null,
    bones: mesh.skeleton.bones.map((b) => b.name),
    morphTargets: mesh.morphTargetDictionary ? Object.keys(mesh.morphTargetDictionary).length : 0,
  },
  clips: clips.map((c) => ({ name: c.name, duration: c.duration })),
  rest: skinnedPositions(mesh),
  frames: [],
};
if (times.length) {
  if (!clips.length) {
    console.error("times given but the file has no animation clip");
    process.exit(2);
  }
  const mixer = new THREE.AnimationMixer(root);
  const action = mixer.clipAction(clips[0]);
  action.setLoop(THREE.LoopOnce, 1);  // LoopRepeat would wrap t = duration to the first frame
  action.clampWhenFinished = true;
  action.play();
  for (const t of times) {
    mixer.setTime(t);
    root.updateMatrixWorld(true);
    report.frames.push({ time: t, positions: skinnedPositions(mesh) });
  }
}
console.log(JSON.stringify(report));
