"""A toy analysis kind, installed only by the tests (tests/test_kinds.py): a plug-in package the way a third party
would write one, seen by tensfem through its ``tensfem.analyses`` entry point and nothing else.

``[analysis] type = "member_lengths"`` writes each member's length, scaled by ``[toy] scale``, to lengths.csv.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tensfem.formats.files import write_csv, write_json
from tensfem.scene.kinds import AnalysisKind, RunRequest, Section
from tensfem.scene.schema import NUM, positive


def run(req: RunRequest) -> dict[str, Any]:
    s = req.composed.structure
    d = s.nodes[s.members[:, 1]] - s.nodes[s.members[:, 0]]
    lengths = np.linalg.norm(d, axis=1) * req.scene.sections["toy"]["scale"]
    write_csv(req.out / "lengths.csv", {"member": np.arange(s.n_members), "length": lengths},
              comment="member lengths [m] × [toy] scale")
    summary = {"status": 0, "message": "measured", "n_members": s.n_members, "total_length": float(lengths.sum())}
    write_json(req.out / "summary.json", summary)
    return summary


KIND = AnalysisKind("member_lengths", "each member's length (a toy plug-in)", run=run,
                    sections={"toy": Section({"scale": (NUM, 1.0, positive)})},
                    describe=lambda scene, s: f"{s['message']}, total length {s['total_length']:.6g} m")
