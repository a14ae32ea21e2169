#!/usr/bin/env python3
"""Render the README's GIF and still of the cat from a recorded lockstep life.

    python scripts/render_readme_media.py                     # docs/media/petcat.{gif,png}
    python scripts/render_readme_media.py --seed 5 --minutes 3
"""

from __future__ import annotations

import sys

from petcat_skills.cli import parse_dataclass_args
from petcat_tools.readme_media import MediaArgs, render


def main(argv: list[str] | None = None) -> int:
    render(parse_dataclass_args(MediaArgs, argv, __doc__.split("\n\n")[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
