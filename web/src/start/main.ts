// Start page entry: the display name, the list of the datasets this browser
// holds keys for, the upload form (its owner key goes into the ring) and the
// Share dialog.
import { KeyRing } from "../collab/keys";
import { listDatasets } from "./api";
import { DatasetList } from "./list";
import { ShareDialog } from "./share";
import { setupUpload } from "./upload";
import { setupName } from "./who";

export function startPage(doc: Document, ring: KeyRing = new KeyRing()): void {
  setupName(doc, ring);
  const share = new ShareDialog(doc, ring);
  const list = new DatasetList(
    doc.getElementById("datasets") as HTMLUListElement,
    doc.getElementById("empty") as HTMLElement,
    ring,
    (d) => share.open(d),
  );
  setupUpload(doc, (up) => {
    // the key is shown this once: into the ring, and not kept anywhere else
    const { owner_key: key, ...d } = up;
    ring.set(d.id, key);
    list.upsert(d);
  });
  listDatasets(ring)
    .then((all) => list.setAll(all))
    .catch((e: Error) => {
      const empty = doc.getElementById("empty") as HTMLElement;
      empty.hidden = false;
      empty.textContent = `Could not load the datasets: ${e.message}`;
    });
}
