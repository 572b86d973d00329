"""`cell bag ...` refuses bad option values with a clear message and exit 2, before it touches the graph
or the disk; the verbs that parse their own options give their own --help."""

from __future__ import annotations

from pathlib import Path

import pytest

from cell_campaign import cli


@pytest.mark.parametrize(('arguments', 'message'), [
    (['bag', 'record', '-o', '{out}'], 'name topics, or give --all or --regex'),
    (['bag', 'record', '-e', '(', '-o', '{out}'], "bad regular expression '('"),
    (['bag', 'record', '-a', '-x', '[', '-o', '{out}'], "bad regular expression '['"),
    (['bag', 'record', '-a', '--queue-depth', '0', '-o', '{out}'], '--queue-depth must be >= 1'),
    (['bag', 'record', '-a', '--max-bag-size', '-5', '-o', '{out}'], '--max-bag-size must be >= 0'),
    (['bag', 'record', '-a', '--max-bag-duration', '-1', '-o', '{out}'], '--max-bag-duration must be 0'),
    (['bag', 'record', '-a', '-o', '{existing}'], 'a bag is never overwritten'),
    (['bag', 'play', '{bag}', '--rate', '0'], '--rate must be > 0'),
    (['bag', 'play', '{bag}', '--clock', '-2'], '--clock, --start-offset, --playback-duration, --wait-for-'),
    (['bag', 'play', '{bag}', '--wait-for-subscribers', '-1'], '--wait-for-subscribers and --wait-for-all-acked'),
    (['bag', 'play', '{bag}', '--wait-for-all-acked', '-1'], 'and --wait-for-all-acked must be >= 0'),
    (['bag', 'play', '{bag}', '--start-offset', '-1'], 'must be >= 0'),
    (['bag', 'play', '{bag}', '--remap', 'nothing'], "--remap 'nothing': expected old:=new"),
    (['bag', 'play', '{bag}', '--regex', '*'], "bad regular expression '*'"),
    (['bag', 'play', '{out}'], 'no such directory'),
    (['bag', 'play', '{existing}'], 'no metadata.yaml'),
    (['bag', 'info', '{existing}'], 'no metadata.yaml'),
    (['bag', 'recover', '{out}'], 'not a bag directory'),
])
def test_bad_option_values_are_named_with_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], arguments: list[str], message: str) -> None:
    (tmp_path / 'existing').mkdir()
    paths = {'out': tmp_path / 'out', 'existing': tmp_path / 'existing', 'bag': tmp_path / 'existing'}
    code = cli.main([a.format(**{k: str(v) for k, v in paths.items()}) for a in arguments])
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE, err
    assert err.startswith('cell: error: ') and message in err, err
    assert not (tmp_path / 'out').exists()  # nothing written


@pytest.mark.parametrize('arguments', [
    ['bag', 'play', 'x', '--rate', 'fast'],
    ['bag', 'record', '-a', '--compression', 'lz4'],
    ['bag', 'record', '-a', '--max-bag-size', '1e6'],
    ['bag', 'frobnicate'],
])
def test_malformed_options_are_refused_by_the_parser(
        capsys: pytest.CaptureFixture[str], arguments: list[str]) -> None:
    with pytest.raises(SystemExit) as exited:
        cli.main(arguments)
    assert exited.value.code == cli.EXIT_USAGE
    assert 'error:' in capsys.readouterr().err


@pytest.mark.parametrize(('verb', 'usage'), [
    ('bag', 'usage: cell bag'), ('redecide', 'usage: cell redecide'), ('view', 'usage: cell view')])
def test_the_delegated_verbs_give_their_own_help(
        capsys: pytest.CaptureFixture[str], verb: str, usage: str) -> None:
    # `cell --help` sends the reader to `cell bag --help`: it is the verb's help, not an error.
    with pytest.raises(SystemExit) as exited:
        cli.main([verb, '--help'])
    assert exited.value.code == 0
    assert capsys.readouterr().out.startswith(usage)


@pytest.mark.parametrize('arguments', [['node', 'gpr_service', '--list'], ['node', '--list', 'gpr_service']])
def test_node_lists_a_packages_executables(capsys: pytest.CaptureFixture[str], arguments: list[str]) -> None:
    assert cli.main(arguments) == 0
    assert capsys.readouterr().out.split() == ['gpr']
