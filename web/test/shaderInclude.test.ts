import { describe, expect, it } from "vitest";
import cases from "../../tests/vectors/includes/cases.json";
import { resolveIncludes, ShaderIncludeError, withVersion } from "../src/core/shaderInclude";

// Raw text through Vite (no Node fs types in this project).
const fixtures = import.meta.glob("../../tests/vectors/includes/**/*.glsl", {
  query: "?raw",
  import: "default",
  eager: true,
}) as Record<string, string>;
const shaders = import.meta.glob("../../shaders/**/*.glsl", { query: "?raw", import: "default", eager: true }) as Record<
  string,
  string
>;

const fixture = (rel: string): string | undefined => fixtures[`../../tests/vectors/includes/${rel}`];

describe("fixtures shared with the Python twin", () => {
  for (const c of cases.cases) {
    it(c.name, () => {
      const source = fixture(`${c.name}/main.glsl`)!;
      const load = (name: string) => fixture(`${c.name}/chunks/${name}.glsl`);
      if (c.expect === "ok") {
        expect(resolveIncludes(source, load, "main.glsl")).toBe(fixture(`${c.name}/expected.glsl`));
      } else {
        let message = "";
        try {
          resolveIncludes(source, load, "main.glsl");
        } catch (e) {
          expect(e).toBeInstanceOf(ShaderIncludeError);
          message = (e as Error).message;
        }
        expect(message).not.toBe("");
        for (const part of c.message ?? []) expect(message).toContain(part);
      }
    });
  }
});

describe("the real terrain program", () => {
  const load = (name: string) => shaders[`../../shaders/chunks/${name}.glsl`];
  const vertex = resolveIncludes(shaders["../../shaders/terrain.vert.glsl"], load, "terrain.vert.glsl");
  const fragment = resolveIncludes(shaders["../../shaders/terrain.frag.glsl"], load, "terrain.frag.glsl");

  it("resolves every include and keeps the version line", () => {
    for (const text of [vertex, fragment]) {
      expect(text).not.toContain("#include");
      expect(text.startsWith("#version 300 es\n")).toBe(true);
    }
    expect(fragment).toContain("vec4 isoContours(");
    expect(fragment).toContain("vec3 isoLight(");
    expect(fragment).toContain("float isoLutIndex(");
  });

  it("gives the same text as the Python resolver would (chunk bodies verbatim)", () => {
    for (const [path, text] of Object.entries(shaders)) {
      if (!path.includes("/chunks/")) continue;
      // a chunk that includes another appears as the pieces around its #include lines
      for (const piece of text.replace(/\n$/, "").split(/^#include <[^>]+>$/m)) {
        if (piece.trim()) expect(fragment).toContain(piece.replace(/^\n|\n$/g, ""));
      }
    }
  });

  it("lets a renderer change the version line and nothing else", () => {
    const v = withVersion(vertex, "#version 330 core");
    expect(v.split("\n")[0]).toBe("#version 330 core");
    expect(v.split("\n").slice(1)).toEqual(vertex.split("\n").slice(1));
    expect(() => withVersion("void main() {}", "")).toThrow(ShaderIncludeError);
  });
});
