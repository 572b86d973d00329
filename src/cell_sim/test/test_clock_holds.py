"""sim_clock's holds at --rtf max: the table of holds and where the clock goes next."""

from __future__ import annotations

import pytest

from cell_sim.clock_holds import HoldTable, next_time_ns

S = 1_000_000_000


def test_unheld_the_clock_moves_one_step_per_tick() -> None:
    assert next_time_ns(5 * S, None, S // 2) == 5 * S + S // 2


def test_held_the_clock_goes_straight_to_the_earliest_hold_and_never_back() -> None:
    assert next_time_ns(5 * S, 9 * S, S // 2) == 9 * S  # a 4 s wait: one jump, however long
    assert next_time_ns(5 * S, 5 * S, S // 2) == 5 * S  # a device at work where it is due: wait for it
    assert next_time_ns(5 * S, 3 * S, S // 2) == 5 * S  # a hold in the past holds; it never turns time back


def test_the_earliest_of_several_holds_rules_and_a_release_lets_the_next_rule() -> None:
    table = HoldTable(lease_s=5.0)
    table.update('/cell/master_robot/wait#1', 9 * S, release=False, wall_s=0.0)
    table.update('/cell/slave_robot/wait#1', 7 * S, release=False, wall_s=0.0)
    table.update('/cell/daq/streams', 8 * S, release=False, wall_s=0.0)
    assert table.earliest_ns() == 7 * S and len(table) == 3
    assert table.holders_at(8 * S) == ['/cell/daq/streams', '/cell/slave_robot/wait#1']
    table.update('/cell/slave_robot/wait#1', 0, release=True, wall_s=0.1)
    assert table.earliest_ns() == 8 * S
    table.update('/cell/daq/streams', 8 * S + S // 4, release=False, wall_s=0.2)  # the next block's time
    assert table.earliest_ns() == 8 * S + S // 4
    table.update('/cell/unknown/wait#3', 0, release=True, wall_s=0.3)  # a release of nothing: no change
    assert len(table) == 2


def test_a_hold_nobody_renews_lapses_so_a_dead_holder_cannot_stop_the_clock() -> None:
    table = HoldTable(lease_s=5.0)
    table.update('/cell/camera/render#4', 3 * S, release=False, wall_s=100.0)
    table.update('/cell/daq/streams', 4 * S, release=False, wall_s=100.0)
    table.update('/cell/daq/streams', 4 * S, release=False, wall_s=104.0)  # renewed
    assert table.expire(104.9) == []
    assert table.expire(105.5) == ['/cell/camera/render#4']
    assert table.earliest_ns() == 4 * S
    assert table.expire(200.0) == ['/cell/daq/streams'] and table.earliest_ns() is None


@pytest.mark.parametrize('until_s', [0.0, 1e-9, 2.5, 1e6])
def test_any_hold_time_is_kept_to_the_nanosecond(until_s: float) -> None:
    table = HoldTable(lease_s=1.0)
    table.update('h', round(until_s * S), release=False, wall_s=0.0)
    assert table.earliest_ns() == round(until_s * S)


def test_holds_taken_back_by_a_restarted_clock_stand_until_renewed_released_or_their_time_is_up() -> None:
    table = HoldTable(lease_s=5.0)
    table.restore({'daq': 30, 'robot': 40, 'camera': 50}, wall_s=100.0, stand_s=15.0)
    assert table.earliest_ns() == 30
    table.update('daq', 0, release=True, wall_s=101.0)  # its holder heard again
    table.update('robot', 45, release=False, wall_s=112.0)
    assert table.expire(114.9) == [] and table.earliest_ns() == 45
    assert table.expire(115.1) == ['camera']  # released while no clock listened: lapsed
    assert table.standing() == {'robot': 45}
