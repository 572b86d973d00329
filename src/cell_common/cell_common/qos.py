"""The QoS profiles the cell's topics share (publishers and subscribers must agree on them), and how
long its action servers keep a finished goal."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# State topics are latched: a late subscriber gets the last value.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The DAQ's sample blocks: best effort with a deep queue (a record's pre-trigger part comes out at once).
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
# One message per cut or hole (features, hole records) that its reader waits for: reliable, queued.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
# The hole records, the campaign's result: queued as RECORD_QOS and latched, the last 100, so that a
# recorder restarted after a crash gets those published while it was down (volatile readers match too).
HOLE_RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

# How long an action server keeps a finished goal, s of its node's clock (simulated time). Its result
# waits that long for a late client, and the goal stays in every message of the action's status
# topic until then, which each client converts to Python at every transition of every goal: with
# rclpy's default of 900 s some 20 holes' worth of goals (a third of the orchestrator's CPU), and
# the camera kept a panel's worth of 2.56 MB images in memory. The cell's clients ask for a goal's
# result as soon as it is accepted (cell_common.calls).
RESULT_KEPT_S = 60
