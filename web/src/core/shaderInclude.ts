/**
 * The `#include <name>` resolver of the terrain program (contract 5). The
 * Python twin is `server/isohypse/shading/includes.py`; both are tested on
 * the real shaders and on `tests/vectors/includes/`.
 *
 * Rules: a line `#include <name>` (name: letters, digits, `_`, `-`, `/`)
 * is replaced by the chunk `chunks/<name>.glsl`, resolved recursively. A
 * chunk already included earlier in the same program is replaced by nothing
 * (so two chunks may both need a third). A missing chunk or a cycle throws,
 * naming the include chain.
 */

/** Matches an include line; the name is group 1. */
const INCLUDE = /^[ \t]*#[ \t]*include[ \t]*<([A-Za-z0-9_\-/]+)>[ \t]*$/;

/** A missing chunk, a cycle or a malformed include line. */
export class ShaderIncludeError extends Error {
  constructor(message: string) {
    super(message);
    this.name = "ShaderIncludeError";
  }
}

/** Returns a chunk's source, or `undefined` if there is no such chunk. */
export type ChunkLoader = (name: string) => string | undefined;

/**
 * Resolve every `#include` in `source`.
 *
 * @param source the program source (vertex or fragment stage)
 * @param load returns the text of `chunks/<name>.glsl`
 * @param origin name of the source, for messages
 * @throws ShaderIncludeError on a missing chunk, a cycle or a bad `#include`
 */
export function resolveIncludes(source: string, load: ChunkLoader, origin = "<source>"): string {
  const done = new Set<string>();
  const expand = (text: string, chain: string[]): string =>
    text
      .split("\n")
      .map((line) => {
        if (!/^[ \t]*#[ \t]*include\b/.test(line)) return line;
        const m = INCLUDE.exec(line.replace(/\r$/, ""));
        if (!m) throw new ShaderIncludeError(`${chain.join(" -> ")}: malformed include line '${line.trim()}'`);
        const name = m[1];
        if (chain.includes(name)) {
          throw new ShaderIncludeError(`include cycle: ${[...chain, name].join(" -> ")}`);
        }
        if (done.has(name)) return `// #include <${name}> (already included)`;
        const chunk = load(name);
        if (chunk === undefined) {
          throw new ShaderIncludeError(`${chain.join(" -> ")}: missing chunk '${name}'`);
        }
        const body = expand(chunk.replace(/\n$/, ""), [...chain, name]);
        done.add(name);
        return body;
      })
      .join("\n");
  return expand(source, [origin]);
}

/**
 * Replace the `#version` line (the only line a renderer may change).
 *
 * @throws ShaderIncludeError if the source does not start with a `#version` line
 */
export function withVersion(source: string, versionLine: string): string {
  const lines = source.split("\n");
  if (!/^#version\b/.test(lines[0] ?? "")) throw new ShaderIncludeError("source does not start with #version");
  lines[0] = versionLine;
  return lines.join("\n");
}
