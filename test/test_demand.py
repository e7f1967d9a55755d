"""Demand: drawing the run's flows, turning ratios, and the routes built from them."""
import re

import numpy as np
import pytest

from sim_ros import demand
from sim_ros.demand import (MAINLINE_FLOW_ID, DemandTable, build_routes, draw_demand,
                            expected_onramp_flows, load_demand_table, mean_turning_ratios,
                            write_routes)

RAMP = re.compile(r'(on|off)\d+')


@pytest.fixture(scope='module')
def table():
    return load_demand_table()


def flat(drawn) -> list[float]:
    values = [drawn.freeway_input_veh_h, *drawn.offramp_mean_veh_h]
    for points in drawn.terminals.values():
        for options in points.values():
            values += list(options.values())
    for approaches in drawn.intersections.values():
        for movements in approaches.values():
            values += list(movements.values())
    return values


# -- Drawing (pure) --------------------------------------------------------------------------

def test_same_seed_same_draw_different_seed_different_draw(table):
    a = draw_demand(table, 1.0, np.random.default_rng(7))
    b = draw_demand(table, 1.0, np.random.default_rng(7))
    c = draw_demand(table, 1.0, np.random.default_rng(8))
    assert a == b
    assert flat(a) != flat(c)
    assert a.freeway_input_veh_h != c.freeway_input_veh_h


def test_no_rng_gives_the_means_times_the_factor(table):
    d = draw_demand(table, 1.4, None)
    assert d.freeway_input_veh_h == pytest.approx(6600 * 1.4)
    assert d.offramp_mean_veh_h == pytest.approx(
        tuple(v * 1.4 for v in (420, 380, 450, 400, 430, 480)))
    assert d.terminals[1]['eastbound']['onramp'] == pytest.approx(410 * 1.4)
    assert d.terminals[6]['eastbound'] == {'east': pytest.approx(245 * 1.4)}
    assert d.intersections[1]['S'] == pytest.approx({'l': 70 * 1.4, 't': 485 * 1.4,
                                                     'r': 65 * 1.4})
    assert d.intersections[7]['W']['r'] == pytest.approx(75 * 1.4)


def test_drawn_values_scatter_around_the_means_and_stay_non_negative(table):
    rng = np.random.default_rng(0)
    inputs = [draw_demand(table, 1.0, rng).freeway_input_veh_h for _ in range(400)]
    assert np.mean(inputs) == pytest.approx(6600, abs=3 * 250 / np.sqrt(400))
    assert np.std(inputs) == pytest.approx(250, rel=0.15)
    wide = DemandTable(freeway_input=(10.0, 1000.0), offramp_mean_veh_h=(),
                       terminals={}, intersections={})
    assert all(draw_demand(wide, 2.0, rng).freeway_input_veh_h >= 0 for _ in range(200))


def test_mean_turning_ratios(table):
    ratios = mean_turning_ratios(table)
    assert sorted(ratios) == list(range(1, 8))
    for k, approaches in ratios.items():
        assert set(approaches) == {'E', 'S', 'W', 'N'}
        for d, y in approaches.items():
            assert sum(y.values()) == pytest.approx(1.0), (k, d)
    # intersection 1, southbound: l 70, t 485, r 65 veh/h
    assert ratios[1]['S']['t'] == pytest.approx(485 / (70 + 485 + 65))
    assert ratios[1]['S']['l'] == pytest.approx(70 / 620)
    # intersection 4, westbound: l 90, t 220, r 75
    assert ratios[4]['W']['r'] == pytest.approx(75 / 385)


# -- Routes on the single-section network ---------------------------------------------------

@pytest.fixture(scope='module')
def single_routes(single_section_net, table):
    drawn = draw_demand(table, 1.0, np.random.default_rng([3, 0xD3A4D]))
    return drawn, build_routes(single_section_net.layout, single_section_net.spec, drawn)


@pytest.mark.requires_sumo
def test_single_section_routes_are_connected_paths(single_section_net, single_routes):
    import sumolib  # requires_sumo: imported only where SUMO is there
    net = sumolib.net.readNet(str(single_section_net.net_file), withInternal=False)
    _, routes = single_routes
    assert len(routes) > 10
    for r in routes:
        assert r.rate_veh_h > 0
        for a, b in zip(r.edges, r.edges[1:]):
            assert net.getEdge(b) in net.getEdge(a).getOutgoing(), (r.flow_id, a, b)
    ids = [r.flow_id for r in routes]
    assert len(ids) == len(set(ids))


@pytest.mark.requires_sumo
def test_single_section_freeway_flows(single_routes):
    drawn, routes = single_routes
    freeway = [r for r in routes if r.origin == 'freeway']
    assert all(r.edges[:2] == ['fw_entry', 'fw_up1'] for r in freeway)
    assert sum(r.rate_veh_h for r in freeway) == pytest.approx(drawn.freeway_input_veh_h,
                                                               rel=1e-9)
    # One section: the exit probability is s-bar_1 / q_in, so off1 carries s-bar_1 x factor.
    off = sum(r.rate_veh_h for r in routes if 'off1' in r.edges)
    assert off == pytest.approx(420 * 1.0, rel=1e-6)
    (main,) = [r for r in routes if r.flow_id == MAINLINE_FLOW_ID]
    assert main.edges == ['fw_entry', 'fw_up1', 's1_dec', 's1_mid_a', 's1_inc', 's1_mid_b',
                          's1_acc', 's1_down', 'fw_exit']
    assert main.rate_veh_h == pytest.approx(drawn.freeway_input_veh_h - 420, rel=1e-9)


@pytest.mark.requires_sumo
@pytest.mark.parametrize('factor', [0.8, 1.6])
def test_single_section_offramp_flow_scales_with_the_factor(single_section_net, table,
                                                            factor):
    drawn = draw_demand(table, factor, None)
    routes = build_routes(single_section_net.layout, single_section_net.spec, drawn)
    off = sum(r.rate_veh_h for r in routes if 'off1' in r.edges)
    assert off == pytest.approx(420 * factor, rel=1e-6)


@pytest.mark.requires_sumo
def test_single_section_onramp_flow_matches_the_arterial_demand(single_section_net, table):
    drawn = draw_demand(table, 1.0, None)
    routes = build_routes(single_section_net.layout, single_section_net.spec, drawn)
    on = sum(r.rate_veh_h for r in routes if 'on1' in r.edges)
    expected = expected_onramp_flows(single_section_net.layout, single_section_net.spec,
                                     drawn)
    assert on == pytest.approx(expected[1], rel=1e-9)
    # by hand: the westbound on-ramp 180 veh/h, plus the eastbound J1 crossers (from the
    # west: 270 through, from the north: 70 left, from the south: 60 right), of whom
    # 410 / (410 + 220) take the ramp
    assert on == pytest.approx(180 + (270 + 70 + 60) * 410 / 630, rel=1e-9)


@pytest.mark.requires_sumo
def test_routes_file_is_well_formed(single_routes, tmp_path):
    import xml.etree.ElementTree as ET
    _, routes = single_routes
    path = tmp_path / 'r.rou.xml'
    write_routes(path, routes, '  <vType id="car"/>', 600)
    root = ET.parse(path).getroot()
    flows = root.findall('flow')
    assert len(flows) == len(routes) == len(root.findall('route'))
    main = next(f for f in flows if f.get('id') == MAINLINE_FLOW_ID)
    rate = next(r.rate_veh_h for r in routes if r.flow_id == MAINLINE_FLOW_ID)
    assert main.get('period') == f'exp({rate / 3600:.6f})'
    assert main.get('end') == '600'
    # Vehicles from the freeway entry enter at a free place of its insertion stretch; the
    # ramps' and the arterial's vehicles at the start of their first edge (SUMO's default).
    entry = {r.flow_id for r in routes if r.origin == 'freeway'}
    assert MAINLINE_FLOW_ID in entry and len(entry) < len(routes)
    assert {f.get('id') for f in flows if f.get('departPos') == 'free'} == entry
    assert all(f.get('departPos') is None for f in flows if f.get('id') not in entry)


# -- Routes on the corridor -----------------------------------------------------------------

@pytest.fixture(scope='module')
def corridor_routes(corridor_net, table):
    drawn = draw_demand(table, 1.0, None)
    return drawn, build_routes(corridor_net.layout, corridor_net.spec, drawn)


def ramps(route) -> list[str]:
    return [e for e in route.edges if RAMP.fullmatch(e)]


@pytest.mark.requires_sumo
def test_corridor_routes_use_the_freeway_at_most_once(corridor_net, corridor_routes):
    import sumolib  # requires_sumo: imported only where SUMO is there
    net = sumolib.net.readNet(str(corridor_net.net_file), withInternal=False)
    _, routes = corridor_routes
    for r in routes:
        used = ramps(r)
        ons = [e for e in used if e.startswith('on')]
        offs = [e for e in used if e.startswith('off')]
        assert len(ons) <= 1 and len(offs) <= 1, r.edges
        if ons and offs:   # on the freeway, then off: never off, then on again
            assert r.edges.index(ons[0]) < r.edges.index(offs[0]), r.edges
        for a, b in zip(r.edges, r.edges[1:]):
            assert net.getEdge(b) in net.getEdge(a).getOutgoing(), (r.flow_id, a, b)


@pytest.mark.requires_sumo
def test_corridor_mainline_flow(corridor_routes, corridor_net):
    drawn, routes = corridor_routes
    (main,) = [r for r in routes if r.flow_id == MAINLINE_FLOW_ID]
    assert main.edges == corridor_net.layout.mainline_edges()
    assert not ramps(main)
    freeway = [r for r in routes if r.origin == 'freeway']
    assert sum(r.rate_veh_h for r in freeway) == pytest.approx(drawn.freeway_input_veh_h,
                                                               rel=1e-6)
    assert sum(r.rate_veh_h for r in routes if 'off1' in r.edges) == pytest.approx(420)


@pytest.mark.requires_sumo
def test_corridor_offramp_flows_equal_s_bar(corridor_net, table, monkeypatch):
    # keep every route, however small, so that the flows add up exactly
    monkeypatch.setattr(demand, 'MIN_ROUTE_RATE_VEH_H', 0.0)
    drawn = draw_demand(table, 1.0, None)
    routes = build_routes(corridor_net.layout, corridor_net.spec, drawn)
    offs = [sum(r.rate_veh_h for r in routes if f'off{i}' in r.edges) for i in range(1, 7)]
    assert offs == pytest.approx(list(drawn.offramp_mean_veh_h), rel=1e-6)
