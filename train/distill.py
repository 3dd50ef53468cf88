"""``python train/distill.py ARGS`` is ``dwenv distill ARGS``: DAgger from a teacher policy
into a plain network (:mod:`dwenv.distillation`, docs/RL.md)."""

from __future__ import annotations

import sys

from dwenv.distillation import main

if __name__ == "__main__":
    sys.exit(main())
