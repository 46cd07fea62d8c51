# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr simulate``: a biplanar X-ray pair of the real-CT phantom (optionally deformed) with ground truth.

Writes into ``--out DIR``:

* ``pa.npy`` / ``lat.npy``: display images float32 in [0, 1] (bone bright), ``pa.png`` / ``lat.png`` the same
  as 16-bit PNG (value * 65535), ``pa_log.npy`` / ``lat_log.npy`` the detector's -log(I/I0);
* ``pa.yaml`` / ``lat.yaml``: CameraInfo-like calibration (width, height, distortion_model, d, k, r, p with
  ``p`` acting on world points in METRES as ROS does; ``r`` identity; plus the pinhole decomposition);
* ``ground_truth.json``: per vertebra pose / landmarks in mm and metres (``anatomy.vertebra_io``) + the
  deformation parameters, the applied transforms and the views;
* ``overlay.png``: both views side by side with each vertebra's projected ground-truth silhouette contour
  (one colour per level, label at the projected body centre);
* ``overlay_bone.png``: the same contours on a bone-only projection (line integrals through the vertebra
  labels of the (deformed) volume alone), where any misfit of the ground truth shows at once;
* ``gt_patches.npz`` (unless ``--no-patches``): per level and view the 3-channel ground-truth DRR patch and
  its transform check.
"""
from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from .. import cli_args as check


def add_arguments(parser):
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0,
                        help="seed of every random draw (default 0)")
    parser.add_argument("--cobb", type=check.real(-90.0, 90.0), default=0.0, help="Cobb angle in degrees (default 0)")
    parser.add_argument("--apex", type=check.level, default="T8", help="apex level of the curve (default T8)")
    parser.add_argument("--half-span", type=check.integer(1, 12), default=4,
                        help="levels from apex to end vertebra (default 4)")
    parser.add_argument("--apex-rotation", type=check.real(-90.0, 90.0), default=None,
                        help="axial rotation at the apex in degrees (default 0.4 x Cobb)")
    parser.add_argument("--jitter-deg", type=check.real(0.0, 30.0), default=1.0,
                        help="per-vertebra rotation jitter (deg)")
    parser.add_argument("--jitter-mm", type=check.real(0.0, 50.0), default=0.5,
                        help="per-vertebra translation jitter (mm)")
    parser.add_argument("--no-view-jitter", action="store_true", help="nominal C-arm geometry")
    parser.add_argument("--undeformed", action="store_true",
                        help="the CT as scanned: no deformity, no jitter, nominal views")
    parser.add_argument("--size", type=check.integer(64, 4096), default=1024,
                        help="detector pixels per side (default 1024)")
    parser.add_argument("--photons", type=check.real(0.0, 1e12), default=1e5,
                        help="photons per unattenuated pixel for Poisson noise (0: noise-free; default 1e5)")
    parser.add_argument("--scatter", type=check.real(0.0, 0.99), default=0.05, help="scatter fraction (default 0.05)")
    parser.add_argument("--patch-size", type=check.integer(16, 1024), default=256)
    parser.add_argument("--no-patches", action="store_true", help="skip the ground-truth DRR patches")
    parser.add_argument("--out", type=check.output_dir, required=True, help="output folder")


def camera_info_dict(view, name):
    """CameraInfo-like dict; ``p`` acts on world points in metres (frame xray_world)."""
    k, r, t = view.krt()
    return {"camera_name": name, "frame_id": "xray_world", "image_width": view.width,
            "image_height": view.height, "distortion_model": "plumb_bob", "d": [0.0] * 5,
            "k": k.reshape(9).tolist(), "r": np.eye(3).reshape(9).tolist(),
            "p": view.camera_info_p().tolist(),
            "pinhole": {"note": "P ~ K [R_world_to_source | t]; t and source in metres",
                        "r_world_to_source": r.reshape(9).tolist(), "t_m": (t / 1000.0).tolist(),
                        "source_position_m": (view.source_position / 1000.0).tolist()}}


def _colour(i, n):
    import cv2

    hsv = np.uint8([[[int(180 * i / max(n, 1)) % 180, 255, 255]]])
    return tuple(int(c) for c in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0])


def silhouette_mask(view, vertices_world, faces):
    """uint8 (H, W) mask of the projected triangles of a mesh (cv2.fillConvexPoly per triangle)."""
    import cv2

    uv = view.project(vertices_world)
    tri = np.round(uv[np.asarray(faces)] * 4).astype(np.int32)  # 2 bits of sub-pixel precision
    mask = np.zeros((view.height, view.width), np.uint8)
    for t in tri:
        cv2.fillConvexPoly(mask, t, 255, lineType=cv2.LINE_8, shift=2)
    return mask


def overlay_picture(images, views, models):
    """BGR uint8 picture: the views side by side, each vertebra's silhouette contour, body centre (dot),
    pedicle centres (rings), endplate centres (crosses) and label."""
    import cv2

    panels = []
    levels = list(models)
    for name, img in images.items():
        view = views[name]
        rgb = cv2.cvtColor((np.clip(img, 0, 1) * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
        for i, lv in enumerate(levels):
            m = models[lv]
            mask = silhouette_mask(view, m.mesh_world().outer, m.mesh.faces)
            contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            col = _colour(i, len(levels))
            cv2.drawContours(rgb, contours, -1, col, 1, cv2.LINE_AA)
            u, v = view.project(m.pose[:3, 3])
            cv2.circle(rgb, (int(round(u)), int(round(v))), 3, col, -1)
            for k, (lu, lv_) in enumerate(view.project(m.landmarks_world())):
                c = (int(round(lu)), int(round(lv_)))
                if k < 2:   # pedicle centres: rings
                    cv2.circle(rgb, c, 4, col, 1, cv2.LINE_AA)
                else:       # endplate centres: crosses
                    cv2.drawMarker(rgb, c, col, cv2.MARKER_CROSS, 7, 1)
            cv2.putText(rgb, lv, (int(u) + 8, int(v) + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.5, col, 1, cv2.LINE_AA)
        cv2.putText(rgb, name, (10, 30), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (255, 255, 255), 2, cv2.LINE_AA)
        panels.append(rgb)
    return np.hstack(panels)


def run(args):
    import cv2
    import yaml

    from ..anatomy.vertebra_io import dump_vertebrae, vertebra_record
    from ..geometry.projection import VIEW_NAMES
    from .geometry import CArmGeometry
    from .variants import make_variant
    from .xray import hu_to_mu, simulate_biplanar

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    geometry = CArmGeometry().scaled(args.size)
    if args.undeformed:
        variant = make_variant(seed=args.seed, cobb_deg=0.0, jitter_deg=0.0, jitter_mm=0.0, view_jitter=False,
                               geometry=geometry)
    else:
        variant = make_variant(seed=args.seed, cobb_deg=args.cobb, apex=args.apex, half_span=args.half_span,
                               apex_rotation_deg=args.apex_rotation, jitter_deg=args.jitter_deg,
                               jitter_mm=args.jitter_mm, view_jitter=not args.no_view_jitter, geometry=geometry)
    t1 = time.perf_counter()
    views = {n: variant.views[n] for n in VIEW_NAMES}
    xr = simulate_biplanar(hu_to_mu(variant.hu), variant.affine, views, photons=args.photons or None,
                           scatter_fraction=args.scatter, seed=args.seed)
    t2 = time.perf_counter()
    for name, im in xr.items():
        np.save(out / f"{name}.npy", im.display.astype(np.float32))
        np.save(out / f"{name}_log.npy", im.log_image.astype(np.float32))
        cv2.imwrite(str(out / f"{name}.png"), np.round(im.display * 65535).astype(np.uint16))
        with open(out / f"{name}.yaml", "w", encoding="utf-8") as f:
            yaml.safe_dump(camera_info_dict(im.view, name), f, sort_keys=False)
    records = [vertebra_record(lv, m.pose, m.landmarks_local) for lv, m in variant.models.items()]
    dump_vertebrae(records, out / "ground_truth.json", params=variant.params,
                   applied_transforms_mm={lv: t.tolist() for lv, t in variant.transforms.items()},
                   views={n: {"p_mm": v.p.tolist(), "width": v.width, "height": v.height}
                          for n, v in views.items()},
                   display_windows={n: im.window for n, im in xr.items()},
                   mesh_source="xdrr_ros.phantom.models.ct_vertebra_models() (local frame; pose_mm applies)")
    cv2.imwrite(str(out / "overlay.png"), overlay_picture({n: xr[n].display for n in views}, views,
                                                          variant.models))
    from .ct import load_ct
    from .xray import line_integrals

    ids = [load_ct().level_ids[lv] for lv in variant.models]
    bone_mu = hu_to_mu(variant.hu) * np.isin(variant.labels, ids)
    bone = {}
    for n, v in views.items():
        li = line_integrals(bone_mu, variant.affine, v)
        bone[n] = li / max(float(np.percentile(li, 99.9)), 1e-6)
    cv2.imwrite(str(out / "overlay_bone.png"), overlay_picture(bone, views, variant.models))
    t3 = time.perf_counter()
    if not args.no_patches:
        from .ground_truth import ground_truth_patches

        patches = ground_truth_patches(variant.models, views, size=args.patch_size)
        arrays = {}
        for lv, per_view in patches.items():
            for n, p in per_view.items():
                arrays[f"{lv}_{n}_image"] = p.image
                arrays[f"{lv}_{n}_a"] = p.a
        np.savez_compressed(out / "gt_patches.npz", **arrays)
    t4 = time.perf_counter()
    summary = {"out": str(out), "levels": list(variant.models), "seconds": {
        "variant": round(t1 - t0, 2), "xray_pair": round(t2 - t1, 2), "write_overlay": round(t3 - t2, 2),
        "patches": round(t4 - t3, 2)}}
    print(json.dumps(summary))
    return 0
