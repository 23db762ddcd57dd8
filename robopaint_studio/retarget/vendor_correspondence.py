"""The vendor's retarget JSON (``exrh_to_dh13rh_pre.json`` / ``exlh_to_dh13lh_pre.json``): its taxel map as a
:class:`~robopaint_studio.retarget.correspondence.Correspondence`, and its costs as retargeting parameters.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from robopaint_studio.models.dexh13 import DexH13Model
from robopaint_studio.models.glove import GloveModel
from robopaint_studio.models.kinematic_model import KinematicModel
from robopaint_studio.retarget.correspondence import (
    Correspondence,
    build_default_correspondence,
    concat_indices,
    nearest_rows,
)

__all__ = ["load_vendor_correspondence", "vendor_params"]


def vendor_params(cfg: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(RetargetParams-compatible dict, ignored vendor settings) from a parsed vendor retarget JSON.

    ``anchor_position_cost`` -> ``lambda_pos`` and ``tactile_weight`` (the vendor's anchors are both link
    keypoints and taxels); ``anchor_direction_cost`` -> ``lambda_dir``; ``wrist_cost`` -> ``wrist_prior_pos``
    and ``wrist_prior_rot``; ``consistent_cost`` -> ``smoothness``; ``max_iterations`` -> ``iterations``;
    ``src_hand_scale / tgt_hand_scale`` -> ``hand_scale``. Ignored: ``joint_limit_cost`` (our joint limits are
    hard bounds), ``lr`` and ``tau`` (the vendor's gradient-descent step and stopping rule, no counterpart in
    a Gauss-Newton solver).
    """
    ik = dict(cfg.get("ik_cfg", {}))
    w = dict(ik.get("cost_weights", {}))
    out: dict[str, Any] = {}
    ignored: dict[str, Any] = {}
    table = {
        "anchor_position_cost": ("lambda_pos", "tactile_weight"),
        "anchor_direction_cost": ("lambda_dir",),
        "wrist_cost": ("wrist_prior_pos", "wrist_prior_rot"),
        "consistent_cost": ("smoothness",),
    }
    for k, v in w.items():
        if k in table:
            for name in table[k]:
                out[name] = float(v)
        else:
            ignored[f"cost_weights.{k}"] = v
    if "max_iterations" in ik:
        out["iterations"] = int(ik["max_iterations"])
    for k in ("lr", "tau"):
        if k in ik:
            ignored[k] = ik[k]
    src, tgt = float(cfg.get("src_hand_scale", 1.0)), float(cfg.get("tgt_hand_scale", 1.0))
    if tgt > 0:
        out["hand_scale"] = src / tgt
    return out, ignored


def _vendor_anchor_dir(json_path: Path, cfg: Mapping[str, Any], key: str) -> Path | None:
    """``<vendor>/urdfs/<urdf_description>/anchor_points`` of the hand named by ``cfg[key]``, or None."""
    ref = cfg.get(key)
    if not isinstance(ref, str):
        return None
    hand_cfg_root = json_path.resolve().parents[1]  # retarget_config/ (${HAND_CONFIG_PATH})
    p = Path(ref.replace("${HAND_CONFIG_PATH}", str(hand_cfg_root)))
    p = Path(os.path.expandvars(str(p)))
    try:
        desc = json.loads(p.read_text())["urdf_description"]
    except (OSError, ValueError, KeyError):
        return None
    d = hand_cfg_root.parent / "urdfs" / str(desc) / "anchor_points"
    return d if d.is_dir() else None


def _to_model_indices(model: KinematicModel, pad: str, anchors_dir: Path | None, what: str) -> np.ndarray:
    """For each vendor anchor of ``pad`` (vendor order), the model's nearest taxel (pad frame)."""
    ours = model.taxel_poses(pad)[:, :3, 3]
    f = None if anchors_dir is None else anchors_dir / f"{pad}.npy"
    if f is not None and f.exists():
        vend = np.asarray(np.load(f), dtype=np.float64).reshape(-1, 4, 4)[:, :3, 3]
        return nearest_rows(vend, ours)
    if model.taxel_uv(pad) is None:  # loaded from the vendor's anchors: the vendor's order
        return np.arange(len(ours))
    raise ValueError(
        f"the vendor's map_index for {pad} refers to the vendor's {what} anchor order, but the vendor anchors "
        f"({f if f is not None else 'anchor_points folder'}) were not found and the model uses our own taxel "
        "layout: pass the anchors folder or load the model with anchors_dir"
    )


def load_vendor_correspondence(
    json_path: str | Path,
    glove: GloveModel,
    dex: DexH13Model,
    *,
    glove_anchors_dir: str | Path | None = None,
    dex_anchors_dir: str | Path | None = None,
    fill_defaults: bool = False,
) -> tuple[Correspondence, dict[str, Any]]:
    """The vendor's taxel map and weights: ``(correspondence, RetargetParams-compatible dict)``.

    ``map_index`` (one list per glove pad in ``mapping_dict``): entry j is the index, among the DexH13
    ``target_link``'s anchors (vendor order, ``anchor_points/<link>.npy``), of the counterpart of the glove
    pad's anchor j (vendor order, ``anchor_points/<pad>.npy``); its length is the glove pad's taxel count
    (M6L 116, S6L 96) and its values run up to the link's count (120). Several glove taxels may share one
    DexH13 taxel.

    Our models' taxel layouts are not the vendor's, so indices are translated by position in the pad frame:
    each of our glove taxels takes the vendor glove anchor nearest to it, that anchor's ``map_index`` entry,
    and the DexH13 taxel of ours nearest to that vendor DexH13 anchor. With models loaded from the vendor's
    anchors this is the identity. The anchors folders are found from the JSON's ``src_hand`` / ``tgt_hand``
    (``<vendor>/urdfs/<urdf_description>/anchor_points``) unless given.

    Mapping entries without ``map_index`` (glove links such as M4L, S3L, S1L -> a DexH13 link, with a
    ``target_scale``) are link-level anchors: they go to ``meta["link_anchors"]``. ``fill_defaults``: add the
    default (u, v) map for pads of :func:`default_pad_map` the vendor leaves without a taxel map (M42L, S32L,
    S22L, ...); off by default, to reproduce the vendor. Raises ``ValueError`` on a malformed file.
    """
    json_path = Path(json_path)
    try:
        cfg = json.loads(json_path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{json_path}: cannot read the vendor retarget config: {exc}") from exc
    mapping = cfg.get("mapping_dict")
    if not isinstance(mapping, dict):
        raise ValueError(f"{json_path}: no mapping_dict")
    g_dir = Path(glove_anchors_dir) if glove_anchors_dir else _vendor_anchor_dir(json_path, cfg, "src_hand")
    d_dir = Path(dex_anchors_dir) if dex_anchors_dir else _vendor_anchor_dir(json_path, cfg, "tgt_hand")

    gp, gt, dl, dt = [], [], [], []
    link_anchors: dict[str, dict[str, Any]] = {}
    for src, entry in mapping.items():
        target = entry.get("target_link")
        if "map_index" not in entry:
            link_anchors[src] = {"target_link": target, "target_scale": entry.get("target_scale")}
            continue
        if src not in glove.pad_names:
            raise ValueError(f"{json_path}: mapping_dict.{src}: not a pad of the glove model")
        if target not in dex.pad_names:
            raise ValueError(f"{json_path}: mapping_dict.{src}.target_link {target!r} is not a DexH13 tactile link")
        mi = np.asarray(entry["map_index"], dtype=np.int64).reshape(-1)
        if not len(mi):
            raise ValueError(f"{json_path}: mapping_dict.{src}.map_index is empty")
        g_ours_to_vendor = nearest_rows(glove.taxel_poses(src)[:, :3, 3], _vendor_positions(g_dir, src, glove, mi))
        d_vendor_to_ours = _to_model_indices(dex, target, d_dir, "DexH13")
        if mi.min() < 0 or mi.max() >= len(d_vendor_to_ours):
            raise ValueError(
                f"{json_path}: mapping_dict.{src}.map_index values must be in 0..{len(d_vendor_to_ours) - 1}"
            )
        idx = d_vendor_to_ours[mi[g_ours_to_vendor]]
        gp += [src] * len(idx)
        gt.append(np.arange(len(idx)))
        dl += [target] * len(idx)
        dt.append(idx)
        link_anchors[src] = {"target_link": target, "target_scale": entry.get("target_scale"), "taxels": True}
    filled: list[str] = []
    if fill_defaults:
        default = build_default_correspondence(glove, dex)
        for pad in default.pad_map:
            if pad not in gp:
                sel = default.pairs_of(pad)
                gp += [pad] * len(sel)
                gt.append(default.glove_taxel[sel])
                dl += default.dex_link[sel].tolist()
                dt.append(default.dex_taxel[sel])
                filled.append(pad)
    params, ignored = vendor_params(cfg)
    corr = Correspondence.from_models(
        glove,
        dex,
        gp,
        concat_indices(gt),
        dl,
        concat_indices(dt),
        meta={
            "source": str(json_path),
            "link_anchors": link_anchors,
            "ignored_vendor_settings": ignored,
            "filled_by_default_map": filled,
            "glove_anchors_dir": None if g_dir is None else str(g_dir),
            "dex_anchors_dir": None if d_dir is None else str(d_dir),
        },
    )
    return corr, params


def _vendor_positions(anchors_dir: Path | None, pad: str, glove: GloveModel, map_index: np.ndarray) -> np.ndarray:
    """(len(map_index), 3) vendor glove anchor positions of ``pad`` (pad frame), vendor order."""
    f = None if anchors_dir is None else anchors_dir / f"{pad}.npy"
    if f is not None and f.exists():
        vend = np.asarray(np.load(f), dtype=np.float64).reshape(-1, 4, 4)[:, :3, 3]
    elif glove.taxel_uv(pad) is None:  # the glove was loaded from the vendor's anchors
        vend = glove.taxel_poses(pad)[:, :3, 3]
    else:
        raise ValueError(
            f"the vendor's map_index for {pad} refers to the vendor's glove anchor order, but the vendor anchors "
            f"({f if f is not None else 'anchor_points folder'}) were not found and the glove model uses our own "
            "taxel layout: pass glove_anchors_dir or load the glove with anchors_dir"
        )
    if len(vend) != len(map_index):
        raise ValueError(f"map_index for {pad} has {len(map_index)} entries but the pad has {len(vend)} anchors")
    return vend
