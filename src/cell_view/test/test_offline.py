"""cell view BAG: the live view's channels for a recorded campaign, from the bag in bags/."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader

from cell_bag.errors import BagError
from cell_bag.reader import BagReader
from cell_view.offline import main, write_view
from cell_view.scene import HoleState, record_state
from cell_view.ws_client import protobuf_decoder

BAG = Path(__file__).resolve().parents[3] / 'bags' / 'campaign_seed0_paper'


def test_a_campaign_bag_gives_the_scene_and_plots_its_records_say(tmp_path: Path) -> None:
    output = tmp_path / 'view.mcap'
    counts = write_view(BAG, output)
    assert counts['/cell/orchestrator/hole_records'] == 308
    scenes, cuts, cells = [], [], []
    with output.open('rb') as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages():
            if channel.topic == '/view/scene':
                assert schema is not None and schema.encoding == 'protobuf'
                scenes.append(protobuf_decoder(schema.name, schema.data)(message.data))
            elif channel.topic == '/view/cuts':
                cuts.append(json.loads(message.data))
            elif channel.topic == '/view/cell':
                cells.append(json.loads(message.data))
    assert len(cuts) == 2 * 308 + sum(1 for c in cuts if c['cut'] == 3)
    assert cells[-1]['holes_done'] == 308 and cells[-1]['state'] == 'DONE'
    # The last panel's holes, as the last scene shows them, against the bag's own records.
    records = BagReader(BAG).decoded(['/cell/orchestrator/hole_records'])['/cell/orchestrator/hole_records']
    last = {int(r.hole): record_state(r) for r in records if int(r.panel) == 7}
    panel = next(e for e in scenes[-1].entities if e.id == 'panel')
    shown = [next(s for s in HoleState if s.value == (c.color.r, c.color.g, c.color.b, c.color.a))
             for c in panel.cylinders]
    assert shown == [last[hole] for hole in range(1, 45)]
    assert HoleState.IN_TOLERANCE_INSPECTED in shown and HoleState.IN_TOLERANCE_PREDICTED in shown


def test_cell_view_refuses_to_overwrite_and_names_a_bag_that_is_not_a_campaigns(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / 'view.mcap').write_bytes(b'')
    assert main([str(BAG), '-o', str(tmp_path / 'view.mcap')]) == 2
    assert 'never overwritten' in capsys.readouterr().err
    with pytest.raises(BagError, match='hole_records'):
        write_view(BAG, tmp_path / 'other.mcap', namespace='/elsewhere')


def spoilt_copy(bag: Path, copy: Path, how: str) -> Path:
    """A copy of ``bag`` whose data file is cut after 200 bytes, or has a chunk spoilt midway."""
    shutil.copytree(bag, copy)
    data = copy / f'{bag.name}_0.mcap'
    content = bytearray(data.read_bytes())
    if how == 'cut':
        del content[200:]
    else:
        content[len(content) // 2:len(content) // 2 + 64] = b'\xff' * 64  # inside a chunk: its CRC fails
    data.write_bytes(bytes(content))
    return copy


@pytest.mark.parametrize('how', ['cut', 'corrupt chunk'])
def test_an_unreadable_bag_leaves_no_view_file_so_the_retry_is_not_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], how: str) -> None:
    bag = spoilt_copy(BAG, tmp_path / 'bag', how)
    assert main([str(bag), '-o', str(tmp_path / 'v.mcap')]) == 2
    assert main([str(bag)]) == 2  # the default output, view.mcap beside the bag
    err = capsys.readouterr().err
    assert err.count('cell: error: ') == 2 and err.count('\n') == 2 and 'unreadable MCAP data' in err, err
    assert not (tmp_path / 'v.mcap').exists() and not (tmp_path / 'view.mcap').exists()  # was: a partial file


def test_an_output_folder_that_does_not_exist_is_named_not_a_traceback(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    output = tmp_path / 'no_such_folder' / 'v.mcap'
    assert main([str(BAG), '-o', str(output)]) == 2  # was: FileNotFoundError from foxglove.open_mcap
    err = capsys.readouterr().err
    assert err.startswith(f'cell: error: {output}: cannot create it') and err.count('\n') == 1, err


def test_a_hole_record_published_again_is_plotted_once(tmp_path: Path) -> None:
    # A resumed orchestrator hands its finished holes' records out again.
    import foxglove  # noqa: PLC0415

    from cell_sim.scenario import load_scenario  # noqa: PLC0415
    from cell_view.channels import ViewChannels  # noqa: PLC0415
    records = BagReader(BAG).decoded(['/cell/orchestrator/hole_records'])['/cell/orchestrator/hole_records'][:3]
    context, output = foxglove.Context(), tmp_path / 'view.mcap'
    view = ViewChannels(context, load_scenario().layout)
    with foxglove.open_mcap(output, context=context):
        for time_ns, record in enumerate([*records, *records]):
            view.on_record(record, time_ns)
    with output.open('rb') as stream:
        cuts = [json.loads(m.data) for _, c, m in make_reader(stream).iter_messages() if c.topic == '/view/cuts']
    assert sorted((c['hole'], c['cut']) for c in cuts) == sorted(
        (int(r.hole), int(cut.cut)) for r in records for cut in r.cuts)
