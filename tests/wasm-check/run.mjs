// Runs the wasm-check module under Node and prints its result as hex.
// Usage: node run.mjs path/to/wasm_check.wasm
import { readFileSync } from "node:fs";

const bytes = readFileSync(process.argv[2]);
const { instance } = await WebAssembly.instantiate(bytes, {});
const len = instance.exports.run();
const ptr = instance.exports.result_ptr();
const out = new Uint8Array(instance.exports.memory.buffer, ptr, len);
process.stdout.write(Buffer.from(out).toString("hex"));
