// The viewer page's build worker (apps/viewer/src/build_worker.rs): the
// page's own WebAssembly module, instantiated again here from the compiled
// WebAssembly.Module the page posts first (so nothing is downloaded or
// compiled twice); every later message is a load or rebuild request for
// build_in_worker, which posts its answer itself. A failure of the module
// (a trap) is posted as an error, so the panel shows it and the page
// replaces this worker.
import init, { build_in_worker } from "./viewer.js";

let ready = null;
self.onmessage = (event) => {
  const data = event.data;
  if (ready === null) {
    ready = init({ module_or_path: data.module });
    return;
  }
  ready
    .then(() => build_in_worker(data))
    .catch((e) => {
      self.postMessage({ id: data.id, error: `the build worker failed: ${e}`, crashed: true });
    });
};
