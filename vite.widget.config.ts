import { defineConfig } from "vite";
import { fileURLToPath } from "node:url";

// The notebook widget (web/src/widget.ts) as one ES module that anywidget
// loads from the Python package: three.js, the tiles renderer and the shared
// shaders inlined, nothing fetched but the tiles.
export default defineConfig({
  build: {
    outDir: "web/dist-widget",
    emptyOutDir: true,
    sourcemap: false,
    lib: {
      entry: fileURLToPath(new URL("web/src/widget.ts", import.meta.url)),
      formats: ["es"],
      fileName: () => "widget.js",
    },
    rollupOptions: { output: { inlineDynamicImports: true } },
  },
});
