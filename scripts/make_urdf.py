"""Generate the UL-EXO7 URDFs (right and left arm) from one table of parameters.

Every number of the model lives here, once; `exo_ctrl/urdf/README.md` gives the
source or the reasoning of each. The left arm is the mirror image of the right
arm in the sagittal (x-z) plane, with joint axes mirrored so that the same joint
angles give mirror-image poses. A test regenerates both files and compares
them with the committed ones as numbers with a tolerance (never as float text),
so edit this table, run the script, commit both.

    python scripts/make_urdf.py            # rewrites exo_ctrl/urdf/ul_exo7_*.urdf
    python scripts/make_urdf.py --check    # exit 1 if the files are stale
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from exo_ctrl import cli  # noqa: E402

URDF_DIR = ROOT / "exo_ctrl" / "urdf"

# --- segment lengths [m] (adjustable on the robot; load_arm rescales them) ---
UPPER_ARM = 0.30  # shoulder centre -> elbow centre (EXO-UL8 model: 0.302)
FOREARM = 0.28  # elbow centre -> wrist centre (EXO-UL8 model: 0.278)
HAND = 0.07  # wrist centre -> handle centre, along the hand

# --- tilted first shoulder axis: the upper-arm direction of the singular set ---
_A1 = (-0.50, -0.60, -0.62)  # posterior, lateral (-y is lateral for the right arm), down


def _unit(v):
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


A1 = _unit(_A1)
# Axis 2 is normal to axis 1 and to the hanging upper arm (z), signed so that a
# positive angle swings the hanging arm forward (+x).
A2 = _unit((-A1[1], A1[0], 0.0))
if -A2[1] < 0.0:  # velocity of the elbow at (0,0,-1) is (-a2y, a2x, 0)
    A2 = tuple(-c for c in A2)


@dataclass(frozen=True)
class JointSpec:
    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]  # origin in the parent link frame [m]
    axis: tuple[float, float, float]  # in the joint frame (= parent orientation)
    lower: float  # [rad]
    upper: float  # [rad]
    effort: float  # [N m]
    velocity: float  # [rad/s]
    damping: float  # viscous [N m s/rad]
    friction: float  # Coulomb [N m]


@dataclass(frozen=True)
class LinkSpec:
    name: str
    mass: float  # [kg]
    com: tuple[float, float, float]  # in the link frame [m]
    box: tuple[float, float, float]  # equivalent solid box (x, y, z) [m] for the inertia
    visual: str  # URDF <geometry> body, in the link frame
    visual_xyz: tuple[float, float, float]
    color: str


d2r = math.pi / 180.0


def joint_table(U: float = UPPER_ARM, L: float = FOREARM) -> list[JointSpec]:
    """The seven joints for segment lengths U, L [m]."""
    return [
        JointSpec(
            "shoulder_abduction",
            "base_link",
            "shoulder_link1",
            (0, 0, 0),
            A1,
            -140 * d2r,
            140 * d2r,
            60.0,
            3.0,
            0.60,
            0.40,
        ),
        JointSpec(
            "shoulder_flexion",
            "shoulder_link1",
            "shoulder_link2",
            (0, 0, 0),
            A2,
            -140 * d2r,
            140 * d2r,
            60.0,
            3.0,
            0.50,
            0.35,
        ),
        JointSpec(
            "shoulder_rotation",
            "shoulder_link2",
            "upper_arm",
            (0, 0, 0),
            (0, 0, 1),
            -90 * d2r,
            90 * d2r,
            30.0,
            3.0,
            0.30,
            0.25,
        ),
        JointSpec(
            "elbow_flexion",
            "upper_arm",
            "forearm",
            (0, 0, -U),
            (0, -1, 0),
            0 * d2r,
            150 * d2r,
            30.0,
            3.0,
            0.30,
            0.25,
        ),
        JointSpec(
            "wrist_pronation",
            "forearm",
            "wrist_link1",
            (0, 0, -L),
            (0, 0, 1),
            # The human forearm's range, full supination (palm forward, 0) through thumb
            # forward (90) to full pronation (180), with 5 deg to spare each side: 190 deg
            # of travel, what a pronation-supination mechanism can have (urdf/README.md).
            -5 * d2r,
            185 * d2r,
            8.0,
            4.0,
            0.08,
            0.06,
        ),
        JointSpec(
            "wrist_flexion",
            "wrist_link1",
            "wrist_link2",
            (0, 0, 0),
            (0, -1, 0),
            -75 * d2r,
            85 * d2r,
            6.0,
            4.0,
            0.05,
            0.04,
        ),
        JointSpec(
            "wrist_deviation",
            "wrist_link2",
            "hand_link",
            (0, 0, 0),
            (1, 0, 0),
            -25 * d2r,
            35 * d2r,
            6.0,
            4.0,
            0.05,
            0.04,
        ),
    ]


_GREY, _BLUE, _ORANGE = "0.55 0.58 0.62 1", "0.20 0.45 0.85 1", "0.95 0.55 0.15 1"


def _cyl(r, h):
    return f'<cylinder radius="{r}" length="{h}"/>'


def link_table(U: float = UPPER_ARM, L: float = FOREARM) -> list[LinkSpec]:
    """The seven moving links for segment lengths U, L [m] (inertias use the nominal lengths)."""
    return [
        # Shoulder arc with its motor, behind and above the shoulder.
        LinkSpec(
            "shoulder_link1",
            3.5,
            (-0.08, -0.06, 0.10),
            (0.16, 0.10, 0.12),
            '<sphere radius="0.055"/>',
            (0, 0, 0),
            _GREY,
        ),
        LinkSpec(
            "shoulder_link2",
            2.0,
            (-0.02, -0.10, 0.04),
            (0.10, 0.12, 0.10),
            '<box size="0.05 0.05 0.08"/>',
            (0, -0.09, 0.02),
            _GREY,
        ),
        # Upper-arm rail with the cuff and the rotation bearing.
        LinkSpec(
            "upper_arm",
            3.0,
            (0, -0.05, -0.5 * U),
            (0.07, 0.07, 0.30),
            _cyl(0.025, U),
            (0, 0, -0.5 * U),
            _BLUE,
        ),
        LinkSpec(
            "forearm",
            1.6,
            (0, -0.04, -0.5 * L),
            (0.06, 0.06, 0.28),
            _cyl(0.02, L),
            (0, 0, -0.5 * L),
            _BLUE,
        ),
        LinkSpec(
            "wrist_link1",
            1.0,
            (0, 0, 0.06),
            (0.08, 0.08, 0.06),
            '<sphere radius="0.03"/>',
            (0, 0, 0),
            _GREY,
        ),
        LinkSpec(
            "wrist_link2",
            0.6,
            (0, -0.05, -0.02),
            (0.04, 0.08, 0.05),
            '<box size="0.02 0.09 0.02"/>',
            (0, -0.045, 0),
            _GREY,
        ),
        LinkSpec(
            "hand_link",
            0.5,
            (0, 0, -0.07),
            (0.05, 0.05, 0.10),
            _cyl(0.015, HAND),
            (0, 0, -0.5 * HAND),
            _ORANGE,
        ),
    ]


def frame_table(U: float = UPPER_ARM, L: float = FOREARM) -> list[tuple[str, str, tuple]]:
    """Named frames: (name, parent link, xyz in the parent link frame [m])."""
    return [
        ("shoulder_center", "base_link", (0, 0, 0)),
        ("upper_arm_cuff", "upper_arm", (0, -0.05, -0.5 * U)),
        ("elbow_center", "upper_arm", (0, 0, -U)),
        ("forearm_cuff", "forearm", (0, -0.04, -0.5 * L)),
        ("wrist_center", "forearm", (0, 0, -L)),
        ("hand", "hand_link", (0, 0, -HAND)),
    ]


def _box_inertia(m, box):
    x, y, z = box
    return (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)


def _fmt(v):
    return " ".join(f"{0.0 if abs(c) < 1e-15 else c:.12g}" for c in v)


def _mirror_p(p, mirror):
    return (p[0], -p[1], p[2]) if mirror else tuple(p)


def _mirror_axis(a, mirror):
    # A rotation about a, seen in a mirror M=diag(1,-1,1), is a rotation about -M a.
    return (-a[0], a[1], -a[2]) if mirror else tuple(a)


def build_urdf(side: str = "right", upper_arm: float = UPPER_ARM, forearm: float = FOREARM) -> str:
    """URDF text of the UL-EXO7 for one side ("right" or "left") and segment lengths [m]."""
    mirror = side == "left"
    name = f"ul_exo7_{side}"
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by scripts/make_urdf.py; edit the table there, not this file. -->",
        f'<robot name="{name}">',
    ]
    for rgba_name, rgba in (("grey", _GREY), ("blue", _BLUE), ("orange", _ORANGE)):
        out.append(f'  <material name="{rgba_name}"><color rgba="{rgba}"/></material>')
    colors = {_GREY: "grey", _BLUE: "blue", _ORANGE: "orange"}
    out.append('  <link name="base_link"/>')
    for link in link_table(upper_arm, forearm):
        ixx, iyy, izz = _box_inertia(link.mass, link.box)
        out += [
            f'  <link name="{link.name}">',
            "    <inertial>",
            f'      <origin xyz="{_fmt(_mirror_p(link.com, mirror))}" rpy="0 0 0"/>',
            f'      <mass value="{link.mass}"/>',
            f'      <inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" '
            f'izz="{izz:.9g}"/>',
            "    </inertial>",
            "    <visual>",
            f'      <origin xyz="{_fmt(_mirror_p(link.visual_xyz, mirror))}" rpy="0 0 0"/>',
            f"      <geometry>{link.visual}</geometry>",
            f'      <material name="{colors[link.color]}"/>',
            "    </visual>",
            "  </link>",
        ]
    for j in joint_table(upper_arm, forearm):
        out += [
            f'  <joint name="{j.name}" type="revolute">',
            f'    <parent link="{j.parent}"/>',
            f'    <child link="{j.child}"/>',
            f'    <origin xyz="{_fmt(_mirror_p(j.xyz, mirror))}" rpy="0 0 0"/>',
            f'    <axis xyz="{_fmt(_mirror_axis(j.axis, mirror))}"/>',
            f'    <limit lower="{j.lower:.12g}" upper="{j.upper:.12g}" effort="{j.effort}" '
            f'velocity="{j.velocity}"/>',
            f'    <dynamics damping="{j.damping}" friction="{j.friction}"/>',
            "  </joint>",
        ]
    for fname, parent, xyz in frame_table(upper_arm, forearm):
        out += [
            f'  <link name="{fname}"/>',
            f'  <joint name="{fname}_joint" type="fixed">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{fname}"/>',
            f'    <origin xyz="{_fmt(_mirror_p(xyz, mirror))}" rpy="0 0 0"/>',
            "  </joint>",
        ]
    out.append("</robot>")
    return "\n".join(out) + "\n"


def same_xml(text_a: str, text_b: str, *, atol: float = 1e-12, rtol: float = 1e-9) -> bool:
    """True when two XML texts have the same elements and attributes, numbers within a tolerance.

    Generated files are compared this way, never as text: the last printed digit of a
    float may differ between CPUs and numpy versions. Attribute values are split on
    white space; tokens that parse as floats must agree to ``atol + rtol * |b|``,
    every other token exactly. Comments are ignored.
    """
    import xml.etree.ElementTree as ET

    def tokens_match(a: str, b: str) -> bool:
        ta, tb = a.split(), b.split()
        if len(ta) != len(tb):
            return False
        for x, y in zip(ta, tb, strict=True):
            try:
                fx, fy = float(x), float(y)
            except ValueError:
                if x != y:
                    return False
                continue
            if not abs(fx - fy) <= atol + rtol * abs(fy):
                return False
        return True

    def same(ea: ET.Element, eb: ET.Element) -> bool:
        if ea.tag != eb.tag or set(ea.attrib) != set(eb.attrib):
            return False
        if not tokens_match((ea.text or ""), (eb.text or "")):
            return False
        if not all(tokens_match(ea.attrib[k], eb.attrib[k]) for k in ea.attrib):
            return False
        ca, cb = list(ea), list(eb)
        return len(ca) == len(cb) and all(same(x, y) for x, y in zip(ca, cb, strict=True))

    try:
        return same(ET.fromstring(text_a), ET.fromstring(text_b))
    except ET.ParseError:
        return False


def main(argv: list[str] | None = None) -> int:
    """Write (or with --check compare) both URDFs; exit 2 for a bad option."""
    return cli.run_cli(_main, argv)


def _main(argv: list[str] | None = None) -> int:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="only check that the files are current"
    )
    parser.add_argument("--out-dir", type=cli.output_dir, default=URDF_DIR)
    args = parser.parse_args(argv)
    stale = []
    for side in ("right", "left"):
        path = args.out_dir / f"ul_exo7_{side}.urdf"
        text = build_urdf(side)
        if args.check:
            if not path.exists() or not same_xml(path.read_text(), text):
                stale.append(str(path))
        else:
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        print("stale: " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
