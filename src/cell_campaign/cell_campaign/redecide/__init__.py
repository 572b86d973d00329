"""Redecide: the two-step procedure run offline on a recorded campaign, under other parameters.

By role: :mod:`.recorded` (a recorded campaign, from its bag), :mod:`.replay` (the port that
serves it to the real procedure, one replay and its judgement; pure), :mod:`.sweep` (a grid of
settings in parallel, its table), :mod:`.plots` (the trade-off figure), :mod:`.verb` (``cell
redecide``). What a replay models is in :mod:`.replay`'s docstring.
"""

from cell_campaign.redecide.plots import write_plots
from cell_campaign.redecide.recorded import (
    RecordedCampaign,
    RecordedCut,
    RecordedHole,
    RedecideError,
    load_campaign,
    recorded_config,
)
from cell_campaign.redecide.replay import POLICIES, InProcessModels, Outcome, ReplayPort, Setting, replay, replay_check
from cell_campaign.redecide.sweep import (
    RANDOM_DRAWS,
    sweep,
    sweep_settings,
    table_text,
    versus_random,
    versus_random_text,
    write_table,
)
from cell_campaign.redecide.verb import redecide_main

__all__ = [
    'POLICIES', 'RANDOM_DRAWS', 'InProcessModels', 'Outcome', 'RecordedCampaign', 'RecordedCut', 'RecordedHole',
    'RedecideError', 'ReplayPort', 'Setting', 'load_campaign', 'recorded_config', 'redecide_main', 'replay',
    'replay_check', 'sweep', 'sweep_settings', 'table_text', 'versus_random', 'versus_random_text', 'write_plots',
    'write_table',
]
