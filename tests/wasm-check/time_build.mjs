// Times the viewer's grid build in WebAssembly under Node (the export
// `build`, `wasm_check::build_sphere`): an icosphere of 20*4^levels
// triangles, the fastest of five builds per size. The page's main thread is
// blocked for that long when an upload of that size is built.
// Usage: node time_build.mjs path/to/wasm_check.wasm
import { readFileSync } from "node:fs";
import { performance } from "node:perf_hooks";

const bytes = readFileSync(process.argv[2]);
const { instance } = await WebAssembly.instantiate(bytes, {});
for (const levels of [4, 5, 6, 7, 8]) {
  let best = Infinity;
  let refs = 0;
  for (let i = 0; i < 5; i++) {
    const start = performance.now();
    refs = instance.exports.build(levels);
    best = Math.min(best, performance.now() - start);
  }
  const triangles = 20 * 4 ** levels;
  console.log(`wasm: ${triangles} triangles, ${refs} references, build ${best.toFixed(1)} ms`);
}
