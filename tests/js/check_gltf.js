// Loads a .glb with three.js's GLTFLoader (Debian's libjs-three, r111) under
// plain node, steps an AnimationMixer to each given time and prints the world
// positions of the skinned mesh's bones as JSON:
//   node tests/js/check_gltf.js FILE.glb T0 T1 ...
// -> {"revision": "111", "skinned_meshes": 1, "bones": [names], "joints": N,
//     "times": [...], "positions": {name: [[x,y,z] per time]}, "vertices": n,
//     "animations": [{"name", "duration", "tracks"}]}
'use strict';
const fs = require('fs');
const path = require('path');
const vm = require('vm');

const root = process.env.THREE_JS_DIR || '/usr/share/javascript/three';
global.TextDecoder = require('util').TextDecoder;
global.THREE = require(path.join(root, 'build/three.js'));
vm.runInThisContext(fs.readFileSync(path.join(root, 'examples/js/loaders/GLTFLoader.js'), 'utf8'), {
  filename: 'GLTFLoader.js',
});

const [file, ...timeArgs] = process.argv.slice(2);
if (!file) {
  console.error('usage: node check_gltf.js FILE.glb [TIME...]');
  process.exit(2);
}
const buf = fs.readFileSync(file);
const data = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
const times = timeArgs.map(Number);

new THREE.GLTFLoader().parse(
  data,
  '',
  (gltf) => {
    const scene = gltf.scene;
    const skinned = [];
    scene.traverse((o) => {
      if (o.isSkinnedMesh) skinned.push(o);
    });
    if (skinned.length === 0) throw new Error('no SkinnedMesh in the file');
    const bones = skinned[0].skeleton.bones;
    const mixer = new THREE.AnimationMixer(scene);
    const clip = gltf.animations[0];
    if (!clip) throw new Error('no animation in the file');
    const action = mixer.clipAction(clip);
    // play once and hold the last pose: with the default LoopRepeat the
    // clip's last keyframe (t == duration) wraps to the first
    action.setLoop(THREE.LoopOnce);
    action.clampWhenFinished = true;
    action.play();
    const positions = {};
    for (const b of bones) positions[b.name] = [];
    const v = new THREE.Vector3();
    for (const t of times) {
      mixer.setTime(t);
      scene.updateMatrixWorld(true);
      for (const b of bones) {
        b.getWorldPosition(v);
        positions[b.name].push([v.x, v.y, v.z]);
      }
    }
    let vertices = 0;
    for (const m of skinned) vertices += m.geometry.attributes.position.count;
    process.stdout.write(
      JSON.stringify({
        revision: THREE.REVISION,
        skinned_meshes: skinned.length,
        bones: bones.map((b) => b.name),
        joints: skinned[0].skeleton.boneInverses.length,
        times,
        positions,
        vertices,
        animations: gltf.animations.map((a) => ({ name: a.name, duration: a.duration, tracks: a.tracks.length })),
      }) + '\n'
    );
  },
  (err) => {
    console.error('GLTFLoader error:', err && err.message ? err.message : err);
    process.exit(1);
  }
);
