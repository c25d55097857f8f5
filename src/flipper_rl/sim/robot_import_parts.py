"""The tables of an imported robot description (:mod:`flipper_rl.sim.robot_import`), each from the
URDF's masses, joints and bounding boxes (:class:`~flipper_rl.sim.robot_import_frame.ImportFrame`) and
the map file, noting what each assumed.

A robot whose tracks are its flippers (the map names no [tracks] links) gets the description's main
tracks as an approximation: a belt between the front and rear flipper pivots, with the flippers' pivot
pulley radius, width and gauge. The description has two main tracks with a flipper pair on each end's
axle and no other topology; the real robot has no belt between its pivots (its body there is raised),
the imported one drives on one.
"""

from __future__ import annotations

import math

import numpy as np

from flipper_rl.sim.robot_import_frame import AXLE_TOLERANCE_M, GEOMETRY_DECIMALS, ImportFrame, box, g, measured, vec
from flipper_rl.sim.robot_import_map import SEAT_FROM_LINK

MAX_LIMIT_DEG = 90.0
"""The widest flipper range the description holds (servos.limit_deg <= 90)."""


def chassis_table(imp: ImportFrame, groups: dict[str, list[str]]) -> dict:
    """[chassis]: the chassis link's bounding box (the map may state any of its sizes), and the mass of
    its part (the links under it that no other part claims)."""
    lo, hi = box(imp.points([imp.chassis]))
    size = centre = None
    if lo is not None:
        size, centre = hi - lo, (hi + lo) / 2
        if abs(centre[0]) > 1e-9 or abs(centre[1]) > 1e-9:
            imp.notes.append(f"chassis: its box is centred on the axles' midpoint (the URDF's is at x {g(centre[0])}, "
                             f"y {g(centre[1])})")
    how, what = "from the chassis link's bounding box", f"link {imp.chassis!r}"
    out = {key: measured(imp, "chassis", key, None if size is None else size[i], how, what)
           for i, key in enumerate(("length_m", "width_m", "height_m"))}
    out["z_m"] = measured(imp, "chassis", "z_m", None if centre is None else centre[2], how, what)
    out["mass_kg"] = imp.mass(groups[imp.chassis], "chassis.mass_kg", imp.chassis)
    if imp.tracks is None:  # the approximated main tracks' mass comes out of the chassis's: the URDF's total stays
        tracks_kg = 2 * float(imp.map.get("tracks", "mass_kg"))
        if tracks_kg >= out["mass_kg"]:
            raise ValueError(f"[tracks] mass_kg={imp.map.get('tracks', 'mass_kg')!r} twice is not below the chassis "
                             f"part's {g(out['mass_kg'])} kg it comes out of; allowed: below {g(out['mass_kg'] / 2)}")
        out["mass_kg"] -= tracks_kg
        imp.notes.append(f"chassis.mass_kg: less the approximated main tracks' 2 x {g(tracks_kg / 2)} kg ([tracks] "
                         "mass_kg; their geoms are the chassis body's in the MJCF, so that body's mass is the same)")
    return out


def tracks_table(imp: ImportFrame, groups: dict[str, list[str]]) -> dict:
    """[tracks]: the axle spacing between the flipper joints, the belt's run from the track parts' bounding
    boxes (the map may state it), the mean of the two tracks' masses; for a robot whose tracks are its
    flippers, :func:`_tracks_from_flippers`."""
    imp.notes.append(f"tracks.axle_spacing_m: {g(imp.axle_spacing_m)}, between the front and rear flipper joints")
    if imp.tracks is None:
        return _tracks_from_flippers(imp, groups)
    masses = [imp.mass(groups[t], "tracks.mass_kg", t) for t in imp.tracks]
    if masses[0] != masses[1]:
        imp.notes.append(f"tracks.mass_kg: the mean of the two tracks' {g(masses[0])} and {g(masses[1])} kg")
    boxes = [box(imp.points(groups[t])) for t in imp.tracks]
    radius = width = gauge = None
    if all(lo is not None for lo, _ in boxes):
        radius = float(np.mean([(hi - lo)[2] / 2 for lo, hi in boxes]))
        width = float(np.mean([(hi - lo)[1] for lo, hi in boxes]))
        gauge = float(abs(np.diff([(hi + lo)[1] / 2 for lo, hi in boxes])[0]))
        for lo, hi in boxes:
            run = hi[0] - lo[0]
            if abs(run - (imp.axle_spacing_m + 2 * radius)) > AXLE_TOLERANCE_M:
                imp.notes.append(f"tracks: a belt runs {g(imp.axle_spacing_m)} m between the flipper axles plus its "
                                 f"pulleys; the track's geometry is {g(run)} m long")
    how, what = "from the track links' bounding boxes", f"links {', '.join(map(repr, imp.tracks))}"
    return {"axle_spacing_m": round(imp.axle_spacing_m, GEOMETRY_DECIMALS),
            "pulley_radius_m": measured(imp, "tracks", "pulley_radius_m", radius, f"{how} (half the height)", what),
            "width_m": measured(imp, "tracks", "width_m", width, how, what),
            "gauge_m": measured(imp, "tracks", "gauge_m", gauge, f"{how} (between their centres)", what),
            "mass_kg": math.fsum(masses) / 2}


def _tracks_from_flippers(imp: ImportFrame, groups: dict[str, list[str]]) -> dict:
    """[tracks] of a robot whose tracks are its flippers, approximated: a belt between the pivots with the
    flippers' pivot pulley radius (half their boxes' height, lying flat), width and gauge (between the left
    and right flippers' centres), and the map's mass; the description then puts the flippers outside it."""
    boxes = imp.flipper_boxes(groups)
    full = len(boxes) == 4  # every flipper measured
    radius = float(np.mean([(hi - lo)[2] / 2 for _, _, lo, hi in boxes])) if full else None
    width = float(np.mean([(hi - lo)[1] for _, _, lo, hi in boxes])) if full else None
    gauge = None
    if full:
        centre = {(end, j.name): (imp.pose(j.child)[1, 3] + (hi + lo)[1] / 2) for end, j, lo, hi in boxes}
        gauge = float(np.mean([abs(centre[(end, a.name)] - centre[(end, b.name)])
                               for end, (a, b) in imp.joints.items()]))
    imp.notes.append("tracks: APPROXIMATED. The map names no track links (the robot's tracks are its flippers); the "
                     "description has two main tracks with a flipper pair on each end's axle, so its main tracks "
                     "are a belt between the flipper pivots with the flippers' pivot pulley radius, width and gauge. "
                     "The real robot has no belt there (its body between the pivots is raised); the imported one "
                     "drives on one")
    how = "from the flipper links' bounding boxes lying flat"
    what = f"links {', '.join(repr(j.child) for js in imp.joints.values() for j in js)}"
    mass = float(imp.map.get("tracks", "mass_kg"))
    imp.notes.append(f"tracks.mass_kg: {g(mass)} from the map file (the URDF has no main track links)")
    return {"axle_spacing_m": round(imp.axle_spacing_m, GEOMETRY_DECIMALS),
            "pulley_radius_m": measured(imp, "tracks", "pulley_radius_m", radius,
                                        f"{how} (half the height: the pivot pulley)", what),
            "width_m": measured(imp, "tracks", "width_m", width, how, what),
            "gauge_m": measured(imp, "tracks", "gauge_m", gauge, f"{how} (between the left and right ones' centres)",
                                what),
            "mass_kg": mass}


def flippers_table(imp: ImportFrame, groups: dict[str, list[str]]) -> dict:
    """[flippers]: the reach and width of the flipper parts' bounding boxes from their pivots (the map may
    state them), the map's tip radius, the mean of the two pairs' masses."""
    pair_kg = {end: math.fsum(imp.mass(groups[j.child], f"flippers.pair_mass_kg ({end})", j.child) for j in joints)
               for end, joints in imp.joints.items()}
    boxes = imp.flipper_boxes(groups)  # lying flat: at the pair's flat angle, the description's 0
    reach = [hi[0] if end == "front" else -lo[0] for end, _, lo, hi in boxes]
    width = [hi[1] - lo[1] for _, _, lo, hi in boxes]
    if pair_kg["front"] != pair_kg["rear"]:
        imp.notes.append(f"flippers.pair_mass_kg: the mean of the front pair's {g(pair_kg['front'])} and the rear "
                         f"pair's {g(pair_kg['rear'])} kg (the description has one pair mass)")
    flat = imp.flat_rad
    if imp.map.get("flippers", "flat_angle_rad") is None:
        imp.notes.append("flippers: joint angle 0 in the URDF is taken as the flippers lying flat (the "
                         "description's 0)")
    else:
        imp.notes.append(f"flippers: URDF joint angle {g(flat['front'])} rad (front), {g(flat['rear'])} rad (rear) is "
                         "the flippers lying flat ([flippers] flat_angle_rad), the description's 0: a joint's angle is "
                         "its flat angle plus the description's (with the sign the joint's axis gives)")
    tip = float(imp.map.get("flippers", "tip_radius_m"))
    full = len(reach) == 4  # every flipper measured
    what = f"links {', '.join(repr(j.child) for js in imp.joints.values() for j in js)}"
    return {"length_m": measured(imp, "flippers", "length_m", float(np.mean(reach)) - tip if full else None,
                                 "from the flipper links' reach past their pivots, less tip_radius_m", what),
            "tip_radius_m": tip,
            "width_m": measured(imp, "flippers", "width_m", float(np.mean(width)) if full else None,
                                "from the flipper links' bounding boxes", what),
            "pair_mass_kg": (pair_kg["front"] + pair_kg["rear"]) / 2, **_topology(imp)}


def _topology(imp: ImportFrame) -> dict:
    """``topology`` where the map states one (a servo per joint: ``"four"``); a map without it has two pairs,
    and the description leaves the default out."""
    topology = imp.map.get("flippers", "topology")
    if topology is None:
        return {}
    imp.notes.append(f"flippers.topology: {topology!r} from the map file (\"four\": each URDF joint its own servo)")
    return {"topology": topology}


def servos_table(imp: ImportFrame) -> dict:
    """[servos]: the flipper joints' limits, efforts and velocities (two pairs: a pair's torque is the sum of
    its joints' efforts), the map's gain and armature.

    Raises:
        ValueError: A joint not about the sideways axis, without effort and velocity, or whose range does
            not contain its pair's flat angle; naming the URDF and the joint.
    """
    limits, pair_torques, speeds, efforts = [], [], [], []
    for end, joints in imp.joints.items():
        want = np.array([0.0, -1.0, 0.0]) if end == "front" else np.array([0.0, 1.0, 0.0])
        torque = 0.0
        for j in joints:
            axis = imp.pose(j.child)[:3, :3] @ np.asarray(j.axis if j.axis is not None else (1, 0, 0), float)
            axis /= np.linalg.norm(axis)
            if abs(abs(axis @ want) - 1) > 1e-6:
                raise ValueError(f"{imp.tree.origin}: joint {j.name!r} ([flippers] {end}) turns about {vec(axis)}; "
                                 "allowed: the sideways axis (0, +-1, 0) of the chassis")
            lim = j.limit
            if lim is None or lim.effort is None or lim.velocity is None or lim.effort <= 0 or lim.velocity <= 0:
                raise ValueError(f"{imp.tree.origin}: joint {j.name!r} ([flippers] {end}) has no <limit> effort and "
                                 "velocity above 0; allowed: both stated (the servo's torque and speed)")
            if j.dynamics is not None and j.dynamics.damping:
                imp.notes.append(f"servos.damping_nms_per_rad: joint {j.name!r}'s <dynamics damping="
                                 f"{g(float(j.dynamics.damping))}> is not used (the speed limit gives the damping)")
            torque += float(lim.effort)
            efforts.append(float(lim.effort))
            speeds.append(float(lim.velocity))
            if j.type == "continuous" or lim.lower is None or lim.upper is None:
                limits.append(math.radians(MAX_LIMIT_DEG))
                imp.notes.append(f"servos.limit_deg: joint {j.name!r} is unlimited; the description's widest range")
                continue
            flat = imp.flat_rad[end]  # the range about the flat angle: the description's 0
            lower, upper = float(lim.lower) - flat, float(lim.upper) - flat
            if axis @ want < 0:  # this joint's positive turns the tip down: mirror its range
                lower, upper = -upper, -lower
                imp.notes.append(f"flippers: joint {j.name!r} turns the tip down for a positive angle; its range "
                                 "is mirrored")
            if min(-lower, upper) <= 0:
                raise ValueError(f"{imp.tree.origin}: joint {j.name!r} ([flippers] {end}) has the range "
                                 f"{g(lower)}..{g(upper)} rad about its flat angle {g(flat)} rad (tip up positive); "
                                 "allowed: a range about the flat angle (the flippers lying flat: [flippers] "
                                 "flat_angle_rad in the map file, 0 where it states none)")
            limits.append(min(-lower, upper))
            if lower != -upper:
                imp.notes.append(f"servos.limit_deg: joint {j.name!r}'s range {g(lower)}..{g(upper)} rad about "
                                 "its flat angle is not symmetric; the description's +- range is the part within it")
        pair_torques.append(torque)
    limit_deg = math.degrees(min(limits))
    if limit_deg > MAX_LIMIT_DEG:
        imp.notes.append(f"servos.limit_deg: the URDF allows +-{g(limit_deg)} deg; the description's widest "
                         f"is +-{MAX_LIMIT_DEG:g}")
        limit_deg = MAX_LIMIT_DEG
    torque_nm, speed = min(pair_torques), min(speeds)
    if imp.map.get("flippers", "topology", "pairs") == "four":  # a servo per joint: its own effort
        torque_nm = min(efforts)
        imp.notes.append(f"servos.torque_nm: {g(torque_nm)} N m per flipper, the weakest joint's effort (a servo "
                         "per joint)" + ("" if len(set(efforts)) == 1 else f" of {', '.join(map(g, efforts))}"))
    elif pair_torques[0] != pair_torques[1]:
        imp.notes.append(f"servos.torque_nm: the weaker pair's (front {g(pair_torques[0])}, rear "
                         f"{g(pair_torques[1])} N m)")
    if imp.map.get("flippers", "topology", "pairs") != "four":
        imp.notes.append(f"servos.torque_nm: {g(torque_nm)} N m per pair, the sum of a pair's joint efforts "
                         "(the description moves a pair as one)")
    imp.notes.append(f"servos.damping_nms_per_rad: torque_nm / {g(speed)} rad/s (the joints' <limit velocity>), "
                     "so the no-load speed is the URDF's")
    return {"kp_nm_per_rad": imp.map.get("servos", "kp_nm_per_rad"), "torque_nm": torque_nm,
            "damping_nms_per_rad": torque_nm / speed, "armature": imp.map.get("servos", "armature"),
            "limit_deg": limit_deg}


def cameras_table(imp: ImportFrame) -> dict:
    """[cameras]: the front camera's and the IMU's link poses (or the map's values), the map's field of view."""
    m, out = imp.map, {"fovy_deg": imp.map.get("cameras", "fovy_deg")}
    front_link = m.get("cameras", "front_link")
    if front_link is None:
        out.update({k: m.get("cameras", k) for k in ("x_m", "z_m", "tilt_deg")})
        imp.notes.append("cameras: x_m, z_m and tilt_deg from the map file (it names no front_link)")
    else:
        front = imp.pose(imp.tree.link(front_link, "[cameras] front_link").name)
        forward = front[:3, 0]
        if forward[0] <= 0:
            raise ValueError(f"{imp.tree.origin}: [cameras] front_link={front_link!r} looks along {vec(forward)}; "
                             "allowed: a link whose x axis points forward (not an optical frame)")
        out["x_m"], out["z_m"] = (round(float(front[i, 3]), GEOMETRY_DECIMALS) for i in (0, 2))
        tilt = math.degrees(math.atan2(-forward[2], forward[0]))
        out["tilt_deg"] = measured(imp, "cameras", "tilt_deg", tilt, "from the front camera link's pitch",
                                   "the front camera link")
    rear_link = m.get("cameras", "rear_link")
    if rear_link is None:
        imp.notes.append("cameras: the back camera mirrors the front one (the map names no rear_link)")
    else:
        rear = imp.pose(imp.tree.link(rear_link, "[cameras] rear_link").name)[:3, 3]
        if abs(rear[0] + out["x_m"]) > 1e-6 or abs(rear[2] - out["z_m"]) > 1e-6:
            imp.notes.append(f"cameras: the back camera mirrors the front one (the URDF's is at x {g(rear[0])}, "
                             f"z {g(rear[2])})")
    imu_link = m.get("cameras", "imu_link")
    if imu_link is None:
        out["imu_z_m"] = m.get("cameras", "imu_z_m")
        imp.notes.append("cameras.imu_z_m: from the map file (it names no imu_link)")
        return out
    imu = imp.pose(imp.tree.link(imu_link, "[cameras] imu_link").name)[:3, 3]
    out["imu_z_m"] = round(float(imu[2]), GEOMETRY_DECIMALS)
    if abs(imu[0]) > 1e-9 or abs(imu[1]) > 1e-9:
        imp.notes.append(f"cameras.imu_z_m: the IMU sits over the axles' midpoint (the URDF's is at x {g(imu[0])}, "
                         f"y {g(imu[1])})")
    return out


def seat_table(imp: ImportFrame, groups: dict[str, list[str]]) -> dict:
    """[seat]: the map's table, with the position and mass of the seat link's part where it names one."""
    seat = {k: v for k, v in imp.map.tables["seat"].items() if k != "link"}
    if imp.seat is not None:
        pose = imp.pose(imp.seat)[:3, 3]
        seat.update(x_m=round(float(pose[0]), GEOMETRY_DECIMALS), z_m=round(float(pose[2]), GEOMETRY_DECIMALS),
                    mass_kg=imp.mass(groups[imp.seat], "seat.mass_kg", imp.seat))
        imp.notes.append(f"seat: {', '.join(SEAT_FROM_LINK)} from link {imp.seat!r} (its origin taken as the seat "
                         "pan's centre)")
    return seat

