"""The kernel's array layouts, derived from their declarations (reachbot.simulation.layout)."""

from __future__ import annotations

import numpy as np
import pytest

import reachbot
from reachbot.simulation import layout as L
from reachbot.simulation.runner import KernelState, new_istate

from reachbot.simulation import layout3d as L3

#: Each declared layout of each dimension with its size and the prefixes of its constants.
LAYOUTS = [(L, L.PARAMS, L.N_PARAMS, ("P_",)), (L, L.ISTATE, L.N_ISTATE, ("S_",)),
           (L, L.FSTATE, L.N_FSTATE, ("F_",)), (L, L.BODY_STATE, L.N_BODY, ("Y_",)),
           (L, L.TIP_STATE, L.N_TIP, ("T_",)), (L, L.EE_STATE, L.N_EE, ("E_",)),
           (L, L.LOG_SCALARS, L.L_BOOM0, ("C_",)), (L, L.LOG_BOOM, L.L_BOOM_STRIDE, ("B_",)),
           (L3, L3.PARAMS, L3.N_PARAMS, ("P_", "P3_")),
           (L3, L3.ISTATE, L3.N_ISTATE, ("S_", "S3_")),
           (L3, L3.STATE, L3.N_STATE, ("Y_",)), (L3, L3.LOG_SCALARS, L3.L3_BOOM0, ("C3_",)),
           (L3, L3.LOG_BOOM, L3.L3_BOOM_STRIDE, ("B3_",))]
IDS = [f"{m.__name__.rsplit('.', 1)[1]}-{p[-1]}" for m, _, _, p in LAYOUTS]
#: The two dimensions' layouts.
DIMENSIONS = [pytest.param(L, id="planar"), pytest.param(L3, id="3d")]


def key(entry) -> str:
    return entry.const if isinstance(entry, L.Column) else entry.name


@pytest.mark.parametrize("module, entries, total, prefixes", LAYOUTS, ids=IDS)
def test_offsets_are_contiguous_unique_and_in_declaration_order(module, entries, total, prefixes):
    names = [key(e) for e in entries]
    assert len(set(names)) == len(names)
    assert all(n.startswith(prefixes) and n.isupper() for n in names)
    at = 0
    covered = []
    for e in entries:
        # every declared name is a module constant: a plain int, the next free slot
        value = getattr(module, key(e))
        assert type(value) is int and value == at == module.OFFSETS[key(e)], key(e)
        n = L.count(e.size)
        covered += range(value, value + n)
        at += n
    assert at == total
    assert covered == list(range(total))  # no gap, no overlap


def test_offset_constants_are_exactly_the_declared_ones():
    declared = {key(e) for m, entries, *_ in LAYOUTS if m is L for e in entries}
    assert set(L.OFFSETS) == declared
    # nothing in the module looks like an offset constant without being declared
    prefixed = {n for n in vars(L) if n[:2] in ("P_", "S_", "F_", "C_", "B_", "Y_", "T_", "E_")}
    assert prefixed == declared
    assert set(L3.OFFSETS) == {key(e) for m, entries, *_ in LAYOUTS if m is L3 for e in entries}


def test_what_both_dimensions_have_is_declared_once():
    # the shared parameters and run state: the first slots of both, one name, one offset
    for shared, planar, spatial in ((L.COMMON_PARAMS, L.PARAMS, L3.PARAMS),
                                    (L.RUN_STATE, L.ISTATE, L3.ISTATE)):
        assert planar[:len(shared)] == spatial[:len(shared)] == shared
        for s in shared:
            assert L.OFFSETS[s.name] == L3.OFFSETS[s.name]
    # the shared columns: one declaration (name, unit, meaning, file type) placed in both logs
    for shared, planar, spatial in ((L.SHARED_SCALARS, L.LOG_SCALARS, L3.LOG_SCALARS),
                                    (L.SHARED_BOOM, L.LOG_BOOM, L3.LOG_BOOM)):
        for decl in (planar, spatial):
            mine = {c.name: c for c in decl}
            for name, c in shared.items():
                assert mine[name][0] == c[0] and mine[name][2:] == c[2:], name
        # and nothing else is declared twice under one name with another meaning
        both = {c.name for c in planar} & {c.name for c in spatial}
        assert both == set(shared)


@pytest.mark.parametrize("module", DIMENSIONS)
def test_a_layout_object_derives_the_log_of_any_boom_count(module):
    lay = module.LAYOUT
    for n in (3, 4, 7):
        names = lay.columns(n)
        assert len(names) == len(set(names)) == lay.n_columns(n)
        assert names[: lay.boom0] == [c.name for c in lay.log_scalars]
        assert names[-1] == lay.log_boom[-1].name.format(i=n - 1)
        assert set(lay.column_docs(n)) == set(names)
        assert set(lay.int_types(n)) | set(lay.piecewise_constant(n)) <= set(names)
        assert lay.empty_log(2, n).shape == (2, lay.n_columns(n))
    istate = lay.new_istate(7, 11)
    assert istate.dtype == np.int64 and istate.shape == (lay.n_istate,)
    for s in lay.istate:
        expected = {"S_LOG_EVERY": 7, "S_MAX_STEPS": 11}.get(s.name, s.init)
        assert istate[lay.offsets[s.name]] == expected, s.name


def test_log_columns_follow_the_declaration():
    assert len(L.COLUMNS) == L.N_COLUMNS == L.L_BOOM0 + L.N_BOOMS * L.L_BOOM_STRIDE
    assert len(set(L.COLUMNS)) == L.N_COLUMNS
    for c in L.LOG_SCALARS:
        assert L.COLUMNS[getattr(L, c.const)] == c.name
    for i in range(L.N_BOOMS):
        for c in L.LOG_BOOM:
            assert "{i}" in c.name
            assert L.COLUMNS[L.L_BOOM0 + i * L.L_BOOM_STRIDE + getattr(L, c.const)] == \
                c.name.format(i=i)
    assert L.empty_log(3).shape == (3, L.N_COLUMNS)
    assert set(L.COLUMN_DOCS) == set(L.COLUMNS)
    # the kernel writes the six body state entries from C_BODY_X on
    body = ["body_x", "body_y", "body_phi", "body_vx", "body_vy", "body_omega"]
    assert L.COLUMNS[L.C_BODY_X:L.C_BODY_X + 6] == body


def test_file_types_follow_the_declaration():
    kinds = {"float", "step", "int8", "int32"}
    assert {c.kind for c in L.LOG_SCALARS + L.LOG_BOOM} <= kinds
    assert set(L.INT_TYPES) == L.INT_COLUMNS
    assert L.INT_COLUMNS == {"stage", "waypoint", "target", "ee_boom", "released", "dist_status",
                             "fos_boom", "fos_mode"} | {f"attached{i}" for i in range(L.N_BOOMS)}
    assert L.INT_TYPES["waypoint"] == L.INT_TYPES["target"] == "int32"
    assert L.PIECEWISE_CONSTANT == ("ref_x", "ref_y", "ref_phi", "ee_ref_x", "ee_ref_y")
    assert not set(L.PIECEWISE_CONSTANT) & L.INT_COLUMNS


def test_fresh_state_takes_the_declared_initial_values():
    istate = new_istate(7, 11)
    assert istate.dtype == np.int64 and istate.shape == (L.N_ISTATE,)
    for s in L.ISTATE:
        expected = {"S_LOG_EVERY": 7, "S_MAX_STEPS": 11}.get(s.name, s.init)
        assert istate[getattr(L, s.name)] == expected, s.name
    assert istate[L.S_FAIL_BOOM] == -1 and istate[L.S_STEP] == 0
    np.testing.assert_array_equal(L.initial(L.FSTATE), np.zeros(L.N_FSTATE))


def test_a_layout_follows_the_number_of_booms():
    decl = (L.Slot("A", 1), L.Slot("PER_BOOM", L.BOOMS), L.Slot("EFFORTS", (L.BOOMS, 2)),
            L.Slot("Z", 3, init=-1))
    for n in (3, 4, 8):
        at, total = L.offsets(decl, n)
        assert at == {"A": 0, "PER_BOOM": 1, "EFFORTS": 1 + n, "Z": 1 + 3 * n}
        assert total == 4 + 3 * n
        fresh = L.initial(decl, n)
        assert fresh.shape == (total,) and (fresh[at["Z"]:] == -1).all()
        assert (fresh[: at["Z"]] == 0).all()
    assert L.columns() == L.COLUMNS
    # adding a quantity is one line: it takes the next slot and the size grows by its count
    at, total = L.offsets(L.PARAMS + (L.Slot("P_NEW", L.BOOMS, "m", "a per-boom parameter"),))
    assert at["P_NEW"] == L.N_PARAMS and total == L.N_PARAMS + L.N_BOOMS


def test_bad_declarations_are_refused():
    with pytest.raises(ValueError, match="twice"):
        L.offsets((L.Slot("A"), L.Slot("A")))
    for size in (-1, 1.5, "boom", True):
        with pytest.raises(ValueError, match="layout size"):
            L.count(size)


def test_docs_are_derived():
    for _, entries, total, _ in LAYOUTS:
        table = L.describe(entries)
        assert len(table.splitlines()) == len(entries)
        assert all(key(e) in table for e in entries)
        assert all(e.doc for e in entries)
    assert "P_REGRASP" in L.__doc__ and "grip_margin{i}" in L.__doc__
    assert "P3_GRAVITY" in L3.__doc__ and "Y_TIPV" in L3.__doc__ and "B3_AZ" in L3.__doc__


@pytest.mark.parametrize("module, scenario", [pytest.param(L, None, id="planar"),
                                              pytest.param(L3, "module", id="3d")])
def test_kernel_writes_every_declared_column(module, scenario):
    # a sentinel in every cell of the log: after a whole traversal no logged cell still holds it
    sc = reachbot.load_scenario(scenario)
    state = KernelState(sc)
    sentinel = -1.2345e300
    state.log[:] = sentinel
    state.advance(10**9)
    run = state.finish()
    names = module.LAYOUT.columns(sc.n_booms)
    assert run.log.shape[1] == len(names) and len(run.log) > 1000
    unwritten = [names[j] for j in np.nonzero((run.log == sentinel).any(axis=0))[0]]
    assert unwritten == []
    # and the body and end-effector stages are both in it
    stage = module.OFFSETS["C_STAGE" if module is L else "C3_STAGE"]
    assert set(np.unique(run.log[:, stage])) == {0.0, 1.0}
