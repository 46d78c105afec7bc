import { afterEach, describe, expect, it, vi } from "vitest";
import { LIST_MAX_PAGES, LIST_PAGE, listDatasets, type Dataset } from "../src/start/api";
import type { KeyRing } from "../src/collab/keys";

const ring = { listHeaders: () => ({ "X-Isohypse-Key": "k1" }) } as unknown as KeyRing;
const ds = (id: string) => ({ id, name: id }) as Dataset;

afterEach(() => vi.unstubAllGlobals());

describe("listDatasets", () => {
  it("follows next_cursor through every page, sending the keys each time", async () => {
    const pages: Record<string, { datasets: Dataset[]; next_cursor: string | null }> = {
      "": { datasets: [ds("c"), ds("b")], next_cursor: "p2" },
      p2: { datasets: [ds("a")], next_cursor: null },
    };
    const urls: string[] = [];
    const fetchMock = vi.fn(async (url: string, init: RequestInit) => {
      urls.push(url);
      expect((init.headers as Record<string, string>)["X-Isohypse-Key"]).toBe("k1");
      const cursor = new URL(url, "http://x").searchParams.get("cursor") ?? "";
      return new Response(JSON.stringify(pages[cursor]), { status: 200 });
    });
    vi.stubGlobal("fetch", fetchMock);
    expect((await listDatasets(ring)).map((d) => d.id)).toEqual(["c", "b", "a"]);
    expect(urls).toEqual([`/api/datasets?limit=${LIST_PAGE}`, `/api/datasets?limit=${LIST_PAGE}&cursor=p2`]);
  });

  it("stops after LIST_MAX_PAGES pages and reports a failing page's message", async () => {
    vi.stubGlobal("fetch", vi.fn(async () =>
      new Response(JSON.stringify({ datasets: [ds("x")], next_cursor: "again" }), { status: 200 })));
    expect(await listDatasets(ring)).toHaveLength(LIST_MAX_PAGES);
    vi.stubGlobal("fetch", vi.fn(async () =>
      new Response(JSON.stringify({ detail: "cursor: not a cursor this listing gave", error: "InvalidParameter" }),
        { status: 422 })));
    await expect(listDatasets(ring)).rejects.toThrow("cursor: not a cursor this listing gave");
  });
});
