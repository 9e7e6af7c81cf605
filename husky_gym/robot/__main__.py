"""Export the robot in a scene as a self-contained MJCF file.

    python -m husky_gym.robot --scene beam --out husky_beam.xml [--beam-width 0.1] [--foot cross]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from husky_gym.robot.model import to_xml
from husky_gym.robot.params import FOOT_KINDS, SCENES, FootParams, RobotParams, SceneParams


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m husky_gym.robot", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="flat", choices=SCENES)
    parser.add_argument("--out", type=Path, required=True, help="MJCF file to write")
    parser.add_argument("--beam-width", type=float, default=SceneParams.beam_width_m,
                        help="beam width, m (beam scene)")
    parser.add_argument("--foot", default="point", choices=FOOT_KINDS)
    args = parser.parse_args(argv)
    try:
        scene = SceneParams(name=args.scene, beam_width_m=args.beam_width)
        robot = RobotParams(foot=FootParams(kind=args.foot))
    except ValueError as err:
        parser.error(str(err))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(to_xml(robot, scene))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
