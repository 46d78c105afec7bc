// The two cameras (map: orthographic top down; 3D: perspective orbit) driven by
// one float64 view description in the tileset frame.
import { Matrix4, Object3D, OrthographicCamera, PerspectiveCamera, Vector3, type Camera } from "three";
import { FOV_DEG, type View } from "../core/params";

const D2R = Math.PI / 180;

// three.js strips scale from a camera's view matrix ("glTF conform"); ours
// carries the exaggeration on purpose, so invert the full world matrix.
function scaled<T extends Camera>(camera: T): T {
  const c = camera as T & { updateMatrixWorld(force?: boolean): void };
  c.updateMatrixWorld = (force?: boolean) => {
    Object3D.prototype.updateMatrixWorld.call(c, force);
    c.matrixWorldInverse.copy(c.matrixWorld).invert();
  };
  c.updateWorldMatrix = (updateParents: boolean, updateChildren: boolean) => {
    Object3D.prototype.updateWorldMatrix.call(c, updateParents, updateChildren);
    c.matrixWorldInverse.copy(c.matrixWorld).invert();
  };
  return camera;
}

const tmpLook = new Matrix4();

/**
 * Cameras for a world frame = tileset frame minus `origin` (so float32 GPU
 * matrices see small numbers). Vertical exaggeration E lives in the cameras:
 * each is posed rigidly in the drawn frame (z times E) and hangs under a
 * parent scaled by 1/E, so camera.matrixWorldInverse = pose^-1 * diag(1,1,E).
 * The tiles group stays unscaled (3d-tiles-renderer wants uniform scale),
 * its culling and SSE see the exaggerated frustum, and raycasts from the
 * camera arrive in the true (unexaggerated) world frame.
 */
export class CameraRig {
  readonly ortho: OrthographicCamera = scaled(new OrthographicCamera(-1, 1, 1, -1, 0.1, 10));
  readonly persp: PerspectiveCamera = scaled(new PerspectiveCamera(FOV_DEG, 1, 0.1, 10));
  private readonly scaler = new Object3D();

  constructor() {
    this.scaler.add(this.ortho, this.persp);
  }
  origin: [number, number, number] = [0, 0, 0];
  /** Horizontal size of the data (m), used for clip planes. */
  extent = 1;
  zRange: [number, number] = [0, 1];
  exaggeration = 1;
  width = 1;
  height = 1;
  view: View = { projection: "map", target: [0, 0, 0], distance: 1, heading: 0, tilt: 0 };

  get camera(): Camera {
    return this.view.projection === "map" ? this.ortho : this.persp;
  }

  setSize(width: number, height: number): void {
    this.width = Math.max(1, width);
    this.height = Math.max(1, height);
    this.apply();
  }

  /** World point (unexaggerated) of a tileset-frame point. */
  toWorld(x: number, y: number, z: number, target = new Vector3()): Vector3 {
    return target.set(x - this.origin[0], y - this.origin[1], z - this.origin[2]);
  }

  fromWorld(p: Vector3): [number, number, number] {
    return [p.x + this.origin[0], p.y + this.origin[1], p.z + this.origin[2]];
  }

  /** World -> view without the exaggeration (the rigid pose's inverse): data-frame directions to view. */
  rigidViewMatrix(target = new Matrix4()): Matrix4 {
    const cam = this.camera;
    return target.copy(cam.matrix).invert();
  }

  /** Metres per CSS pixel at the target (both projections: core/params View). */
  get mpp(): number {
    return (2 * this.view.distance * Math.tan((FOV_DEG * D2R) / 2)) / this.height;
  }

  set mpp(value: number) {
    this.view.distance = (value * this.height) / (2 * Math.tan((FOV_DEG * D2R) / 2));
  }

  apply(): void {
    const v = this.view;
    if (v.projection === "map") v.tilt = 0;
    v.tilt = Math.min(90, Math.max(0, v.tilt));
    v.heading = ((v.heading % 360) + 360) % 360;
    const psi = v.heading * D2R;
    const t = v.tilt * D2R;
    const target = this.toWorld(v.target[0], v.target[1], v.target[2]);
    target.z *= this.exaggeration; // posed in the drawn frame
    const dir = new Vector3(-Math.sin(t) * Math.sin(psi), -Math.sin(t) * Math.cos(psi), Math.cos(t));
    const up = new Vector3(Math.cos(t) * Math.sin(psi), Math.cos(t) * Math.cos(psi), Math.sin(t));
    const zspan = Math.max(1e-6, (this.zRange[1] - this.zRange[0]) * this.exaggeration);
    const reach = Math.max(this.extent, zspan) * 4 + Math.abs(target.z);
    if (v.projection === "map") {
      const cam = this.ortho;
      const hw = (this.mpp * this.width) / 2;
      const hh = (this.mpp * this.height) / 2;
      cam.left = -hw; cam.right = hw; cam.top = hh; cam.bottom = -hh;
      cam.near = 0;
      cam.far = 2 * reach;
      cam.position.copy(target).addScaledVector(dir, reach);
      cam.up.copy(up);
      cam.quaternion.setFromRotationMatrix(tmpLook.lookAt(cam.position, target, up)); // in the drawn frame, not via world
      cam.updateProjectionMatrix();
    } else {
      const cam = this.persp;
      const d = v.distance;
      cam.aspect = this.width / this.height;
      cam.near = Math.max(d / 1000, 1e-3);
      cam.far = d + 2 * reach;
      cam.position.copy(target).addScaledVector(dir, d);
      cam.up.copy(up);
      cam.quaternion.setFromRotationMatrix(tmpLook.lookAt(cam.position, target, up)); // in the drawn frame, not via world
      cam.updateProjectionMatrix();
    }
    this.scaler.scale.set(1, 1, 1 / this.exaggeration);
    this.scaler.updateMatrixWorld(true);
  }

}
