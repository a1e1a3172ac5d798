"""Humanoid joint roles: built-in name maps for common rigs plus structural heuristics.

Retargeting matches joints through *roles* (``Hips``, ``LeftUpperLeg``, ``Chest`` ...,
Unity-humanoid style names). A skeleton's roles come from a built-in table when one
fits (every name it requires is present), otherwise from its structure: feet, hands and
head are found by name (``core.kinematics.limb_chains``), limbs are the chains above
them, ``Hips`` is the lowest common ancestor of both feet and the chest, and ``Chest``
the lowest common ancestor of both hands. Built-in tables cover the rigs in the
project's test corpus:

========== ==========================================================================
rig        example joints
========== ==========================================================================
cmu        CMU 31-joint cgspeed BVH: ``Hips LHipJoint LeftUpLeg LeftLeg LeftFoot``
           ``LeftToeBase LowerBack Spine Spine1 Neck Neck1 Head LeftShoulder LeftArm``
cmu-3dsmax CMU "3dsMax-friendly" (``131_*``): ``LeftHip LeftKnee LeftAnkle LeftToe``
           ``Chest Chest2 LeftCollar LeftShoulder LeftElbow LeftWrist lhand``
cmu-daz    CMU "Daz-friendly": ``hip abdomen chest neck head lCollar lShldr lForeArm``
           ``lHand lButtock lThigh lShin lFoot``
bandai     Bandai Namco: ``joint_Root Hips Spine Chest Neck Head Shoulder_L UpperArm_L``
           ``LowerArm_L Hand_L UpperLeg_L LowerLeg_L Foot_L Toes_L``
mixamo     ``mixamorig:Hips ... mixamorig:LeftToeBase`` (any ``mixamorigN:`` prefix)
cc3        Reallusion CC3: ``(RL_BoneRoot) CC_Base_Hip CC_Base_Pelvis CC_Base_L_Thigh``
           ``CC_Base_L_Calf CC_Base_L_Foot CC_Base_L_ToeBase CC_Base_Spine02 ...``
geno       LaFAN1-resolved Geno: ``Hips Spine..Spine3 Neck Neck1 Head LeftUpLeg LeftLeg``
           ``LeftFoot LeftToeBase``
lafan1     Ubisoft LaFAN1 22 joints: ``Hips Spine Spine1 Spine2 Neck Head LeftUpLeg``
           ``LeftLeg LeftFoot LeftToe``
mocapbank  Vicon-style MocapBank: ``Hips Chest Chest2 LeftCollar LeftShoulder``
           ``LeftElbow LeftWrist LeftHip LeftKnee LeftAnkle``
========== ==========================================================================

The spine and neck joints between ``Hips``, ``Chest`` and ``Head`` are matched by their
fractional position along the chain, so a 2-joint spine maps onto a 4-joint one.
Fingers are matched by name (thumb/index/middle/ring/pinky and the joint's place in
its finger).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from mocapcli.core.kinematics import limb_chains
from mocapcli.core.naming import side_of
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import MotionError

__all__ = ["RIGS", "LIMB_ROLES", "Roles", "find_roles", "strip_prefix", "detect_rig"]

#: Limb roles, per side ("Left"/"Right" + role).
LIMB_ROLES = ("Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot",
              "Toes")
_SIDES = ("Left", "Right")

_L = {"Shoulder": "LeftShoulder", "UpperArm": "LeftArm", "LowerArm": "LeftForeArm",
      "Hand": "LeftHand", "UpperLeg": "LeftUpLeg", "LowerLeg": "LeftLeg", "Foot": "LeftFoot",
      "Toes": "LeftToeBase"}


def _sided(left: dict[str, str], right_of) -> dict[str, str]:
    out = {}
    for role, name in left.items():
        out["Left" + role] = name
        out["Right" + role] = right_of(name)
    return out


def _lr(name: str) -> str:
    return name.replace("Left", "Right", 1)


#: Built-in rigs: ``requires`` (names that must all exist, after prefix stripping),
#: ``excludes`` (names that must not), and ``roles`` (role -> joint name).
RIGS: dict[str, dict] = {
    "cmu": {
        "requires": ("Hips", "LHipJoint", "LeftUpLeg", "LowerBack", "Spine1", "LeftForeArm"),
        "excludes": (),
        "roles": {"Hips": "Hips", "Chest": "Spine1", "Head": "Head", **_sided(_L, _lr)},
    },
    "cmu-3dsmax": {
        "requires": ("Hips", "LeftHip", "LeftKnee", "LeftAnkle", "Chest2", "lhand"),
        "excludes": (),
        "roles": {"Hips": "Hips", "Chest": "Chest2", "Head": "Head", **_sided(
            {"Shoulder": "LeftCollar", "UpperArm": "LeftShoulder", "LowerArm": "LeftElbow",
             "Hand": "LeftWrist", "UpperLeg": "LeftHip", "LowerLeg": "LeftKnee",
             "Foot": "LeftAnkle", "Toes": "LeftToe"}, _lr)},
    },
    "mocapbank": {
        "requires": ("Hips", "Chest2", "LeftCollar", "LeftWrist", "LeftHip", "LeftAnkle"),
        "excludes": ("lhand",),
        "roles": {"Hips": "Hips", "Chest": "Chest2", "Head": "Head", **_sided(
            {"Shoulder": "LeftCollar", "UpperArm": "LeftShoulder", "LowerArm": "LeftElbow",
             "Hand": "LeftWrist", "UpperLeg": "LeftHip", "LowerLeg": "LeftKnee",
             "Foot": "LeftAnkle"}, _lr)},
    },
    "cmu-daz": {
        "requires": ("hip", "abdomen", "chest", "lThigh", "lShin", "lFoot"),
        "excludes": (),
        "roles": {"Hips": "hip", "Chest": "chest", "Head": "head", **_sided(
            {"Shoulder": "lCollar", "UpperArm": "lShldr", "LowerArm": "lForeArm",
             "Hand": "lHand", "UpperLeg": "lThigh", "LowerLeg": "lShin", "Foot": "lFoot"},
            lambda n: "r" + n[1:])},
    },
    "bandai": {
        "requires": ("joint_Root", "Hips", "UpperLeg_L", "LowerLeg_L", "Foot_L", "Chest"),
        "excludes": (),
        "roles": {"Hips": "Hips", "Chest": "Chest", "Head": "Head", **_sided(
            {"Shoulder": "Shoulder_L", "UpperArm": "UpperArm_L", "LowerArm": "LowerArm_L",
             "Hand": "Hand_L", "UpperLeg": "UpperLeg_L", "LowerLeg": "LowerLeg_L",
             "Foot": "Foot_L", "Toes": "Toes_L"}, lambda n: n[:-1] + "R")},
    },
    "mixamo": {
        "prefix": r"mixamorig\d*:",
        "requires": ("Hips", "Spine2", "LeftUpLeg", "LeftForeArm", "LeftToeBase"),
        "excludes": (),
        "roles": {"Hips": "Hips", "Chest": "Spine2", "Head": "Head", **_sided(_L, _lr)},
    },
    "cc3": {
        "requires": ("CC_Base_Hip", "CC_Base_L_Thigh", "CC_Base_L_Calf", "CC_Base_Spine02"),
        "excludes": (),
        "roles": {"Hips": "CC_Base_Hip", "Chest": "CC_Base_Spine02", "Head": "CC_Base_Head",
                  **_sided({"Shoulder": "CC_Base_L_Clavicle", "UpperArm": "CC_Base_L_Upperarm",
                            "LowerArm": "CC_Base_L_Forearm", "Hand": "CC_Base_L_Hand",
                            "UpperLeg": "CC_Base_L_Thigh", "LowerLeg": "CC_Base_L_Calf",
                            "Foot": "CC_Base_L_Foot", "Toes": "CC_Base_L_ToeBase"},
                           lambda n: n.replace("_L_", "_R_"))},
    },
    "geno": {
        "requires": ("Hips", "Spine3", "LeftUpLeg", "LeftToeBase", "Neck1", "LeftForeArm"),
        "excludes": (),
        "roles": {"Hips": "Hips", "Chest": "Spine3", "Head": "Head", **_sided(_L, _lr)},
    },
    "lafan1": {
        "requires": ("Hips", "Spine2", "LeftUpLeg", "LeftToe", "LeftForeArm"),
        "excludes": ("Spine3", "LeftToeBase"),
        "roles": {"Hips": "Hips", "Chest": "Spine2", "Head": "Head",
                  **_sided({**_L, "Toes": "LeftToe"}, _lr)},
    },
}

_FINGERS = {"thumb": "Thumb", "index": "Index", "middle": "Middle", "mid": "Middle",
            "ring": "Ring", "pinky": "Little", "little": "Little", "pinkie": "Little"}
_FINGER_RE = re.compile(r"(thumb|index|middle|mid|ring|pinky|pinkie|little)", re.IGNORECASE)
_HELPER_RE = re.compile(r"(twist|share|roll|nub|corrective|helper)", re.IGNORECASE)


def strip_prefix(name: str) -> str:
    """A joint name without namespace prefixes (``mixamorig:``, ``Bip01 ``...)."""
    name = re.sub(r"^.*:", "", name)
    name = re.sub(r"^(Bip0?1[ _]|Bip[ _])", "", name)
    return name


@dataclass(frozen=True)
class Roles:
    """A skeleton's humanoid roles.

    ``joints`` maps role names to joint indices. ``spine`` and ``neck`` are the joints
    strictly between ``Hips`` and ``Chest`` and between ``Chest`` and ``Head``, bottom
    up, with ``spine_fraction``/``neck_fraction`` their positions along the chain
    (0 at the lower end, 1 at the upper). ``rig`` names the built-in table used (or
    ``"heuristic"``); ``above_hips`` lists the joints above ``Hips`` (a reference root
    such as ``joint_Root`` or ``RL_BoneRoot``).
    """

    joints: dict[str, int]
    spine: tuple[int, ...] = ()
    spine_fraction: tuple[float, ...] = ()
    neck: tuple[int, ...] = ()
    neck_fraction: tuple[float, ...] = ()
    rig: str = "heuristic"
    above_hips: tuple[int, ...] = ()
    fingers: dict[str, int] = field(default_factory=dict)

    def get(self, role: str) -> int | None:
        return self.joints.get(role, self.fingers.get(role))

    def all_roles(self) -> dict[str, int]:
        """Every role including the numbered spine/neck roles and fingers."""
        out = dict(self.joints)
        out.update(self.fingers)
        return out


def detect_rig(skeleton: Skeleton) -> str | None:
    """Name of the built-in rig whose required joints the skeleton has (or None)."""
    names = {strip_prefix(n) for n in skeleton.names}
    raw = set(skeleton.names)
    best = None
    for rig, spec in RIGS.items():
        if "prefix" in spec and not any(re.match(spec["prefix"], n) for n in raw):
            continue
        if all(r in names for r in spec["requires"]) and \
                not any(e in names for e in spec["excludes"]):
            if best is None or len(spec["requires"]) > len(RIGS[best]["requires"]):
                best = rig
    return best


def _lca(skeleton: Skeleton, joints) -> int:
    chains = [skeleton.chain(j) for j in joints]
    common = 0
    for level in zip(*chains):
        if all(x == level[0] for x in level):
            common = level[0]
        else:
            break
    return int(common)


def _side(skeleton: Skeleton, j: int) -> str | None:
    s = side_of(strip_prefix(skeleton.names[j]))
    if s is None:
        low = strip_prefix(skeleton.names[j])
        if low[:1] in ("l", "L") and low[1:2].isupper():
            s = "left"
        elif low[:1] in ("r", "R") and low[1:2].isupper():
            s = "right"
    return s


def _fractions(skeleton: Skeleton, chain: list[int]) -> list[float]:
    """Cumulative bone length along ``chain`` (first..last joint), normalized."""
    lengths = [0.0] + [float(skeleton.bone_lengths[j]) for j in chain[1:]]
    cum = np.cumsum(lengths)
    total = cum[-1]
    if total <= 0:
        return list(np.linspace(0, 1, len(chain)))
    return list(cum / total)


def _structural(skeleton: Skeleton) -> dict[str, int]:
    """Roles from the tree shape and limb names."""
    roles: dict[str, int] = {}
    limbs = limb_chains(skeleton)
    for kind, ends, up in (("Foot", limbs.feet, ("LowerLeg", "UpperLeg")),
                           ("Hand", limbs.hands, ("LowerArm", "UpperArm"))):
        for end in ends:
            side = _side(skeleton, end)
            if side is None:
                continue
            S = "Left" if side == "left" else "Right"
            if S + kind in roles:
                continue
            roles[S + kind] = end
            j = end
            for role in up:
                j = int(skeleton.parents[j])
                if j < 0:
                    break
                roles[S + role] = j
    for S in _SIDES:
        foot = roles.get(S + "Foot")
        if foot is not None:
            from mocapcli.ops.contacts import toe_of  # local: contacts imports nothing here
            toe = toe_of(skeleton, foot)
            if toe is not None and not skeleton.end_sites[toe]:
                roles[S + "Toes"] = toe
    if limbs.head >= 0:
        roles["Head"] = limbs.head
    hands = [roles[s + "Hand"] for s in _SIDES if s + "Hand" in roles]
    if len(hands) == 2:
        roles["Chest"] = _lca(skeleton, hands)
    elif "Head" in roles:
        roles["Chest"] = int(skeleton.parents[skeleton.parents[roles["Head"]]]) \
            if skeleton.parents[roles["Head"]] > 0 else 0
    feet = [roles[s + "Foot"] for s in _SIDES if s + "Foot" in roles]
    anchors = feet + ([roles["Chest"]] if "Chest" in roles else [])
    if len(anchors) >= 2:
        roles["Hips"] = _lca(skeleton, anchors)
    elif feet:
        roles["Hips"] = _lca(skeleton, feet)
    # Shoulders (clavicles): the joint above the upper arm when it is not the chest.
    for S in _SIDES:
        ua = roles.get(S + "UpperArm")
        if ua is not None:
            p = int(skeleton.parents[ua])
            if p >= 0 and p != roles.get("Chest"):
                roles[S + "Shoulder"] = p
    return roles


def _fingers(skeleton: Skeleton, roles: dict[str, int]) -> dict[str, int]:
    out: dict[str, int] = {}
    for S in _SIDES:
        hand = roles.get(S + "Hand")
        if hand is None:
            continue
        for j in skeleton.descendants(hand)[1:]:
            if skeleton.end_sites[j]:
                continue
            name = strip_prefix(skeleton.names[j])
            mt = _FINGER_RE.search(name)
            if not mt or _HELPER_RE.search(name):
                continue
            finger = _FINGERS[mt.group(1).lower()]
            # Place in the finger: count ancestors (below the hand) of the same finger.
            depth = 1
            p = int(skeleton.parents[j])
            while p != hand and p >= 0:
                pn = strip_prefix(skeleton.names[p])
                pm = _FINGER_RE.search(pn)
                if pm and _FINGERS[pm.group(1).lower()] == finger:
                    depth += 1
                p = int(skeleton.parents[p])
            key = f"{S}{finger}{depth}"
            out.setdefault(key, j)
    return out


def find_roles(skeleton: Skeleton, rig: str = "auto") -> Roles:
    """Humanoid roles of a skeleton from a built-in table (``rig="auto"`` picks the one
    that fits, ``"heuristic"`` forces the structural guess) filled in by structure."""
    index = {strip_prefix(n): j for j, n in enumerate(skeleton.names)}
    chosen = detect_rig(skeleton) if rig == "auto" else (None if rig == "heuristic" else rig)
    if chosen is not None and chosen not in RIGS:
        raise MotionError(f"unknown rig {rig!r}: use auto, heuristic or one of "
                          f"{', '.join(RIGS)}")
    roles = _structural(skeleton)
    if chosen is not None:
        for role, name in RIGS[chosen]["roles"].items():
            if name in index:
                roles[role] = index[name]
            elif role.endswith("Toes"):
                roles.pop(role, None)
    if "Hips" not in roles:
        raise MotionError("cannot find the hips: the skeleton has no feet or hands named "
                          "like foot/ankle/hand/wrist; give a joint map")
    hips = roles["Hips"]
    above = tuple(j for j in skeleton.chain(hips)[:-1])
    spine, sfrac, neck, nfrac = (), (), (), ()
    if "Chest" in roles and hips in skeleton.chain(roles["Chest"]):
        ch = list(skeleton.chain(roles["Chest"], to=hips))
        f = _fractions(skeleton, ch)
        spine, sfrac = tuple(ch[1:-1]), tuple(f[1:-1])
        if "Head" in roles and roles["Chest"] in skeleton.chain(roles["Head"]):
            nk = list(skeleton.chain(roles["Head"], to=roles["Chest"]))
            f = _fractions(skeleton, nk)
            neck, nfrac = tuple(nk[1:-1]), tuple(f[1:-1])
    return Roles(roles, spine, sfrac, neck, nfrac, chosen or "heuristic", above,
                 _fingers(skeleton, roles))
