"""The network generator: specs, the built SUMO networks (checked with sumolib), the cache.

Builds run netconvert (tenths of a second each); nothing here runs a simulation.
"""
import dataclasses
import hashlib
import json
import os
import sys

import pytest

from sim_ros.network import Layout, NetworkBuildError
from sim_ros.network import build as network_build
from sim_ros.network import build_network, cache_dir, find_binary, load_network_spec

DIRECTIONS = ('E', 'S', 'W', 'N')


def read(built):
    import sumolib  # only the requires_sumo tests read a built network
    return sumolib.net.readNet(str(built.net_file), withInternal=False)


def edge_ids(net) -> set[str]:
    return {e.getID() for e in net.getEdges()}


# -- Specs (pure) -------------------------------------------------------------------------

def test_corridor_spec_shape_and_digest():
    spec = load_network_spec('corridor')
    assert spec.n_intersections == 7
    assert len(spec.sections) == 6
    assert [s.onramp for s in spec.sections] == [True] * 5 + [False]
    assert all(s.offramp for s in spec.sections)
    assert spec.freeway.lanes == 5
    assert spec.incident.section == 4 and spec.incident.lane == 0
    # section i is the arterial link beside it times the curvature factor 1.0667
    assert spec.section_length_m(1) == pytest.approx(1450 * 1.0667)
    assert spec.digest() == load_network_spec('corridor').digest()
    changed = dataclasses.replace(spec, freeway=dataclasses.replace(spec.freeway, lanes=4))
    assert changed.digest() != spec.digest()
    longer = dataclasses.replace(spec, spacing_m=(1450, 1550, 1500, 1500, 1450, 1551))
    assert longer.digest() != spec.digest()


def test_single_section_and_isolated_specs():
    single = load_network_spec('single_section')
    assert single.n_intersections == 1 and len(single.sections) == 1
    assert single.section_length_m(1) == 1600
    assert single.freeway.upstream_zone_m == 1000 and single.freeway.entry_m == 600
    iso = load_network_spec('isolated_intersection')
    assert iso.freeway is None and iso.sections == () and iso.n_intersections == 1


# -- The corridor, checked in the built SUMO network -----------------------------------------

@pytest.mark.requires_sumo
def test_corridor_freeway_ramps_and_signals(corridor_net):
    net = read(corridor_net)
    ids = edge_ids(net)
    assert {f'off{i}' for i in range(1, 7)} <= ids
    assert {f'on{i}' for i in range(1, 6)} <= ids
    assert 'on6' not in ids and 'off7' not in ids
    for eid in ['fw_entry', 'fw_exit'] + [f'fw_up{u}' for u in range(1, 5)] + \
            [f's{i}_down' for i in range(1, 7)]:
        assert net.getEdge(eid).getLaneNumber() == 5, eid
        assert net.getEdge(eid).getSpeed() == pytest.approx(100 / 3.6, abs=0.01)
    for i in range(1, 7):   # deceleration lane beside the 5 lanes before each off-ramp
        assert net.getEdge(f's{i}_dec').getLaneNumber() == 6
    for i in range(1, 6):   # acceleration lane beside the 5 lanes after each on-ramp
        assert net.getEdge(f's{i}_acc').getLaneNumber() == 6
    assert 's6_acc' not in ids
    tls = {t.getID() for t in net.getTrafficLights()}
    assert tls == {f'J{k}' for k in range(1, 8)} | {f'M{i}' for i in range(1, 6)}


@pytest.mark.requires_sumo
def test_corridor_ramp_and_arterial_geometry(corridor_net):
    net = read(corridor_net)
    for i in range(1, 6):
        on = net.getEdge(f'on{i}')
        assert on.getLength() >= 300
        assert on.getLaneNumber() == 1
        assert net.getEdge(f'meter{i}').getFromNode().getID() == f'M{i}'
    for k in range(1, 8):
        for d in DIRECTIONS:
            app = net.getEdge(f'j{k}_{d}_app')
            assert app.getLaneNumber() == 4
            assert app.getLength() == pytest.approx(100)
            assert app.getToNode().getID() == f'J{k}'
            # the westbound link of an interchange carries the off-ramp's added lane
            lanes = 3 if (d == 'W' and k <= 6) else 2
            assert net.getEdge(f'j{k}_{d}_link').getLaneNumber() == lanes


@pytest.mark.requires_sumo
def test_corridor_offramp_terminal_is_a_free_right_turn_into_an_added_lane(corridor_net):
    import xml.etree.ElementTree as ET
    net = read(corridor_net)
    cons = {(c.get('from'), c.get('fromLane'), c.get('to'), c.get('toLane')): c.get('state')
            for c in ET.parse(corridor_net.net_file).getroot().iter('connection')
            if not c.get('from').startswith(':')}
    for i in range(1, 7):
        off = net.getEdge(f'off{i}')
        assert off.getLaneNumber() == 2
        # the deceleration lane feeds both ramp lanes
        assert {(c.getTo().getID(), c.getToLane().getIndex())
                for c in net.getEdge(f's{i}_dec').getLanes()[0].getOutgoing()} == \
            {(f'off{i}', 0), (f'off{i}', 1)}
        # right lane: only to the added lane 0 of the westbound link, with no yield;
        # left lane: only the left turn east
        assert [(c.getTo().getID(), c.getToLane().getIndex())
                for c in off.getLanes()[0].getOutgoing()] == [(f'j{i}_W_link', 0)]
        assert cons[(f'off{i}', '0', f'j{i}_W_link', '0')] == 'M'
        assert [(c.getTo().getID(), c.getToLane().getIndex())
                for c in off.getLanes()[1].getOutgoing()] == [(f'x{i}_east', 0)]
        # nothing else enters the added lane; the cross street keeps its two lanes
        feeders = {ln.getEdge().getID() for ln in net.getEdge(f'j{i}_W_link').getLanes()[0]
                   .getIncoming()}
        assert feeders == {f'off{i}'}
        assert {(c.getTo().getID(), c.getToLane().getIndex())
                for ln in net.getEdge(f'x{i}_west').getLanes()
                for c in ln.getOutgoing()} >= {(f'j{i}_W_link', 1), (f'j{i}_W_link', 2)}


@pytest.mark.requires_sumo
def test_corridor_acceleration_lane_is_a_forced_merge(corridor_net):
    net = read(corridor_net)
    for i in range(1, 6):
        lanes = net.getEdge(f's{i}_acc').getLanes()
        assert lanes[0].getOutgoing() == []          # the acceleration lane just ends
        for ln in range(1, 6):
            targets = [(c.getTo().getID(), c.getToLane().getIndex())
                       for c in lanes[ln].getOutgoing()]
            assert targets == [(f's{i}_down', ln - 1)]
        # only the meter edge feeds the acceleration lane
        feeders = {lane.getEdge().getID() for lane in lanes[0].getIncoming()}
        assert feeders == {f'meter{i}'}


@pytest.mark.requires_sumo
def test_corridor_total_freeway_length_is_about_16_km(corridor_net):
    net = read(corridor_net)
    lay = corridor_net.layout
    mainline = lay.mainline_edges()
    assert mainline[0] == 'fw_entry' and mainline[-1] == 'fw_exit'
    total = sum(net.getEdge(e).getLength() for e in mainline)
    # 1200 entry + 4000 upstream zone + 9000 * 1.0667 sections + 1200 exit = 16000 m
    assert total == pytest.approx(16_000, rel=0.05)
    for sec in lay.sections:
        length = sum(net.getEdge(e).getLength() for e in sec.edges)
        assert length == pytest.approx(sec.length_m, abs=0.05)
        assert sec.length_m == pytest.approx(corridor_net.spec.section_length_m(sec.index))


@pytest.mark.requires_sumo
def test_corridor_mainline_is_connected_lane_by_lane(corridor_net):
    net = read(corridor_net)
    main = corridor_net.layout.mainline_edges()
    for a, b in zip(main, main[1:]):
        assert net.getEdge(b) in net.getEdge(a).getOutgoing(), (a, b)


@pytest.mark.requires_sumo
def test_corridor_incident_site(corridor_net):
    net = read(corridor_net)
    lay = corridor_net.layout
    assert lay.incident_section == 4 and lay.incident_lane == 0
    sec = lay.sections[3]
    assert sec.incident_edge == 's4_inc'
    assert sec.edges == ['s4_dec', 's4_mid_a', 's4_inc', 's4_mid_b', 's4_acc', 's4_down']
    assert net.getEdge('s4_inc').getLength() == pytest.approx(60)
    assert net.getEdge('s4_mid_a').getLength() == pytest.approx(350)


@pytest.mark.requires_sumo
def test_every_intersection_has_16_signal_links(corridor_net, isolated_net):
    for built in (corridor_net, isolated_net):
        net = read(built)
        for inter in built.layout.intersections:
            assert len(inter.links) == 16
            # right, 2 through and left lane of each of the 4 approaches
            assert sorted(inter.links) == sorted(
                (d, m) for d in DIRECTIONS for m in ('r', 't', 't', 'l'))
            tl = next(t for t in net.getTrafficLights() if t.getID() == inter.tls)
            assert sorted(tl.getLinks()) == list(range(16))


# -- The small networks ---------------------------------------------------------------------

@pytest.mark.requires_sumo
def test_isolated_intersection(isolated_net):
    net = read(isolated_net)
    lay = isolated_net.layout
    assert lay.sections == [] and lay.entry_edge is None and lay.mainline_edges() == []
    assert [t.getID() for t in net.getTrafficLights()] == ['J1']
    assert not any(e.startswith(('fw_', 'on', 'off', 's1_')) for e in edge_ids(net))
    for d in DIRECTIONS:
        assert net.getEdge(f'j1_{d}_app').getLaneNumber() == 4
        assert net.getEdge(f'j1_{d}_app').getLength() == pytest.approx(100)
        # 1 km legs in each direction: 900 m link + 100 m approach
        assert net.getEdge(f'j1_{d}_link').getLength() == pytest.approx(900)
        assert net.getEdge(f'j1_out_{d}').getLaneNumber() == 2
    assert set(lay.entrances) == {'N_end', 'S_end', 'W1', 'E1'}


@pytest.mark.requires_sumo
def test_single_section(single_section_net):
    net = read(single_section_net)
    lay = single_section_net.layout
    (sec,) = lay.sections
    assert sec.edges == ['s1_dec', 's1_mid_a', 's1_inc', 's1_mid_b', 's1_acc', 's1_down']
    assert (sec.onramp, sec.onramp_meter_edge, sec.meter_tls, sec.offramp, sec.merge_edge) == \
        ('on1', 'meter1', 'M1', 'off1', 's1_acc')
    assert sum(net.getEdge(e).getLength() for e in sec.edges) == pytest.approx(1600, abs=0.05)
    assert lay.mainline_edges() == ['fw_entry', 'fw_up1'] + sec.edges + ['fw_exit']
    assert {t.getID() for t in net.getTrafficLights()} == {'J1', 'M1'}
    assert lay.freeway_speed_kmh == 100
    assert len(lay.intersections[0].links) == 16


@pytest.mark.requires_sumo
def test_layout_json_round_trip(single_section_net):
    lay = single_section_net.layout
    again = Layout.from_json(lay.to_json())
    assert again == lay
    assert isinstance(again.intersections[0].links[0], tuple)


# -- The cache ------------------------------------------------------------------------------

@pytest.mark.requires_sumo
def test_cache_follows_ftc_cache_dir(ftc_cache_dir, single_section_net):
    assert cache_dir() == ftc_cache_dir
    assert single_section_net.folder.parent == ftc_cache_dir / 'networks'
    assert (single_section_net.folder / 'layout.json').exists()


@pytest.mark.requires_sumo
def test_second_build_reuses_the_folder(tmp_path):
    spec = load_network_spec('isolated_intersection')
    first = build_network(spec, cache=tmp_path)
    mtime = first.net_file.stat().st_mtime_ns
    second = build_network(spec, cache=tmp_path)
    assert second.folder == first.folder
    assert second.net_file.stat().st_mtime_ns == mtime
    assert second.layout == first.layout
    forced = build_network(spec, cache=tmp_path, force=True)
    assert forced.folder == first.folder
    assert forced.net_file.stat().st_mtime_ns != mtime


@pytest.mark.requires_sumo
def test_a_build_waits_for_one_in_progress_and_takes_its_network(tmp_path):
    # two processes that need the same network on a cold cache: the second waits on the
    # lock file while the first builds, then finds the network built and builds nothing
    import fcntl
    import threading

    from sim_ros.network import build as build_module
    spec = load_network_spec('isolated_intersection')
    name = build_network(spec, cache=tmp_path / 'probe').folder.name  # its cache folder
    root = tmp_path / 'cache' / 'networks'
    root.mkdir(parents=True)
    (tmp_path / 'cache' / 'locks').mkdir()
    got = {}
    with open(tmp_path / 'cache' / 'locks' / f'network-{name}.lock', 'a') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)        # the first process, building
        waiter = threading.Thread(target=lambda: got.update(
            built=build_network(spec, cache=tmp_path / 'cache')))
        waiter.start()
        waiter.join(timeout=1.0)
        assert waiter.is_alive()                # it waits on the lock
        first = build_module._build(spec, find_binary('netconvert'), root, root / name)
        mtime = first.net_file.stat().st_mtime_ns
    waiter.join(timeout=60)
    assert got['built'].folder == first.folder
    assert got['built'].net_file.stat().st_mtime_ns == mtime   # not built again
    assert [p.name for p in root.iterdir()] == [name]


@pytest.mark.requires_sumo
def test_a_changed_spec_gets_its_own_folder(tmp_path):
    spec = load_network_spec('isolated_intersection')
    other = dataclasses.replace(spec, arterial=dataclasses.replace(spec.arterial,
                                                                   approach_m=120))
    a, b = build_network(spec, cache=tmp_path), build_network(other, cache=tmp_path)
    assert a.folder != b.folder
    assert a.folder.exists() and b.folder.exists()
    assert read(b).getEdge('j1_S_app').getLength() == pytest.approx(120)


@pytest.mark.requires_sumo
def test_a_folder_without_layout_is_rebuilt(tmp_path):
    spec = load_network_spec('isolated_intersection')
    built = build_network(spec, cache=tmp_path)
    (built.folder / 'layout.json').unlink()
    again = build_network(spec, cache=tmp_path)
    assert again.folder == built.folder
    assert (again.folder / 'layout.json').exists()


@pytest.mark.requires_sumo
def test_failing_netconvert_leaves_nothing_in_the_cache(tmp_path, monkeypatch):
    monkeypatch.setattr(network_build, 'find_binary', lambda name: '/bin/false')
    spec = load_network_spec('isolated_intersection')
    with pytest.raises(NetworkBuildError, match="netconvert failed for network "
                                                "'isolated_intersection'"):
        build_network(spec, cache=tmp_path)
    assert list((tmp_path / 'networks').iterdir()) == []


@pytest.mark.requires_sumo
def test_netconvert_rejecting_the_input_leaves_nothing(tmp_path, monkeypatch):
    real_generate = network_build._generate

    def broken(spec, net_file):
        xml, layout = real_generate(spec, net_file)
        xml.edges.append('  <edge id="dangling" from="J1" to="nowhere" numLanes="1"/>')
        return xml, layout
    monkeypatch.setattr(network_build, '_generate', broken)
    with pytest.raises(NetworkBuildError, match='nowhere'):
        build_network(load_network_spec('isolated_intersection'), cache=tmp_path)
    assert list((tmp_path / 'networks').iterdir()) == []


@pytest.mark.requires_sumo
def test_missing_netconvert_names_the_binary(tmp_path, monkeypatch):
    monkeypatch.setenv('SUMO_HOME', str(tmp_path / 'no_sumo'))
    monkeypatch.setenv('PATH', str(tmp_path / 'empty_bin'))
    monkeypatch.setitem(sys.modules, 'sumo', None)   # the eclipse-sumo wheel: not importable
    with pytest.raises(NetworkBuildError) as info:
        find_binary('netconvert')
    message = str(info.value)
    assert "'netconvert' not found" in message
    assert os.path.join(str(tmp_path / 'no_sumo'), 'bin', 'netconvert') in message
    assert 'eclipse-sumo' in message and 'SUMO_HOME' in message
    with pytest.raises(NetworkBuildError, match="'netconvert' not found"):
        build_network(load_network_spec('isolated_intersection'), cache=tmp_path)
    assert not (tmp_path / 'networks').exists()


def test_the_optional_junction_keys_change_the_digest_and_their_absence_does_not():
    spec = load_network_spec('single_section')
    assert spec.incident.lane_drop is None and spec.freeway.onramp_merge is None
    without = dataclasses.asdict(spec)
    del without['incident']['lane_drop']      # the spec as it was before the keys existed
    del without['freeway']['onramp_merge']
    assert spec.digest() == hashlib.sha256(
        json.dumps(without, sort_keys=True).encode()).hexdigest()[:16] == 'b5d1a47c35d7e1bf'
    # (the shipped single section's digest, which names its cached build)
    lane_drop = dataclasses.replace(spec, incident=dataclasses.replace(spec.incident,
                                                                       lane_drop='zipper'))
    merge = dataclasses.replace(spec, freeway=dataclasses.replace(spec.freeway,
                                                                  onramp_merge='zipper'))
    assert len({spec.digest(), lane_drop.digest(), merge.digest()}) == 3


@pytest.mark.requires_sumo
def test_a_zipper_merge_joins_the_acceleration_lane_to_the_right_lane(tmp_path):
    spec = load_network_spec('single_section')
    built = build_network(dataclasses.replace(spec, freeway=dataclasses.replace(
        spec.freeway, onramp_merge='zipper')), cache=tmp_path)
    net = read(built)
    acc, down = net.getEdge('s1_acc'), net.getEdge('s1_down')
    assert acc.getToNode().getType() == 'zipper'
    to_lane = sorted((c.getFromLane().getIndex(), c.getToLane().getIndex())
                     for c in acc.getOutgoing()[down])
    assert to_lane == [(0, 0), (1, 0), (2, 1), (3, 2), (4, 3), (5, 4)]
    # as shipped, the acceleration lane has no continuation (a forced merge)
    shipped = read(build_network(spec, cache=tmp_path))
    assert shipped.getEdge('s1_acc').getToNode().getType() == 'priority'
    assert 0 not in {c.getFromLane().getIndex() for c in
                     shipped.getEdge('s1_acc').getOutgoing()[shipped.getEdge('s1_down')]}


@pytest.mark.requires_sumo
@pytest.mark.parametrize('kind', ['zipper', 'priority'])
def test_a_lane_drop_ends_the_incident_lane_at_a_node_of_its_type(tmp_path, kind):
    spec = load_network_spec('single_section')
    built = build_network(dataclasses.replace(spec, incident=dataclasses.replace(
        spec.incident, lane_drop=kind)), cache=tmp_path)
    net = read(built)
    inc, before, after = (net.getEdge(e) for e in ('s1_inc', 's1_mid_a', 's1_mid_b'))
    assert (before.getLaneNumber(), inc.getLaneNumber(), after.getLaneNumber()) == (5, 4, 5)
    assert before.getToNode().getType() == kind
    # lane 0 ends and joins lane 1's continuation; lanes 1-4 go straight on
    to_lane = {c.getFromLane().getIndex(): c.getToLane().getIndex()
               for c in before.getOutgoing()[inc]}
    assert sorted(to_lane.items()) == [(0, 0), (1, 0), (2, 1), (3, 2), (4, 3)]
    # and the lane starts again after the site: nothing enters s1_mid_b's lane 0
    entering = sorted(c.getToLane().getIndex() for c in inc.getOutgoing()[after])
    assert entering == [1, 2, 3, 4]
