"""Lab tests kept in a folder as they finish (``warpdem lab calibrate``'s ``DIR/tests``), so that a long series
goes on where it stopped."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from .conditions import run_lab_many

__all__ = ["LabRowCache"]


class LabRowCache:
    """The rows of :func:`run_lab_many` kept in a folder, one JSON file a test, so that a long series stopped half
    way (a time limit, a lost machine) goes on where it stopped when run again: ``rows(settings_list)`` runs only
    the tests not kept. A test's key is the SHA-256 of the scene, its settings, the code that runs a lab test
    (:func:`warpdem.calibration.runs.code_digest`) and the device's kind (the CPU, or a GPU's architecture: the
    same code gives the same numbers there); kept are finished tests and those the servo refused (the same test
    refuses again), not a failure of the machine (a lost worker). Each file, ``{"settings": ..., "row": ...}``, is
    written whole. This module is not in the code digest: it keeps rows, it makes none.

    Attributes:
        folder: Where the rows are kept (created).
        scene: The scene every test applies its settings to.
        device: Warp device of the tests ("cpu", "cuda:0").
        made: Tests run by this object (not taken from the folder).
    """

    def __init__(self, folder, scene, device: str = "cpu"):
        import warp as wp

        from ..calibration.runs import code_digest
        from ..scene.usd import scene_text

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.scene = scene
        self.device = device
        dev = wp.get_device(device)
        kind = "cpu" if dev.is_cpu else f"cuda sm_{dev.arch}"
        self._base = {"scene": hashlib.sha256(scene_text(scene).encode()).hexdigest(), "code": code_digest(lab=True),
                      "device": kind}
        self.made = 0

    def key(self, settings: dict) -> str:
        text = json.dumps({**self._base, "settings": {k: repr(v) for k, v in sorted(settings.items())}},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    def rows(self, settings_list: list, **run_options) -> list[dict]:
        """The row of every test of ``settings_list``, those not kept run by :func:`run_lab_many` (``run_options``:
        its ``workers``, ``samples``, ...) and kept as each batch of them finishes. A kept file that cannot be
        read (cut short by a full disk, say) counts as not kept."""
        keys = [self.key(s) for s in settings_list]
        out = [None] * len(keys)
        todo = []
        for i, k in enumerate(keys):
            row = self._load(k)
            if row is None:
                todo.append(i)
            else:
                out[i] = row
        if todo:
            def keep(indices, rows):
                for j, row in zip(indices, rows):
                    i = todo[j]
                    out[i] = row
                    if row.get("status") == "done" or str(row.get("error", "")).startswith("servo:"):
                        self._store(keys[i], settings_list[i], row)

            made = run_lab_many(self.scene, [settings_list[i] for i in todo], device=self.device, on_rows=keep,
                                **run_options)
            for i, row in zip(todo, made):
                out[i] = row
            self.made += len(todo)
        return out

    def _load(self, key: str) -> dict | None:
        path = self.folder / f"{key}.json"
        try:
            return json.loads(path.read_text())["row"]
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def _store(self, key: str, settings: dict, row: dict) -> None:
        from ..scene.files import atomic_write_text

        clean = {k: (v.item() if hasattr(v, "item") and getattr(v, "size", 1) == 1 else v) for k, v in row.items()}
        atomic_write_text(self.folder / f"{key}.json",
                          json.dumps({"settings": {k: repr(v) for k, v in settings.items()}, "row": clean}))
