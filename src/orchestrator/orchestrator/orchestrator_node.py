"""orchestrator: runs the two-step active-learning procedure (paper table 2).

Interfaces (relative to the node's namespace):

- ``~/state`` (cell_msgs/CellState, latched) and ``~/hole_records``
  (cell_msgs/HoleRecord, one per finished hole); ``/diagnostics``;
- services ``~/start`` (cell_msgs/StartCampaign), ``~/pause``, ``~/resume``
  and ``~/abort`` (std_srvs/Trigger);
- clients of the robots' and the feed drive's actions, the inspector's
  Inspect action and the GPR services, and a subscription to the feature
  extractor's ``feature_extractor/features``.

The state machine comes with issue #7; until then the cell stays IDLE and
Start refuses with a message saying so.
"""

from __future__ import annotations

from cell_msgs.action import Clamp, Countersink, Inspect, MoveToHole, SetPivot
from cell_msgs.msg import CellState, CutFeatures, HoleRecord
from cell_msgs.srv import GprPredict, GprTrain, StartCampaign
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from cell_bringup.node_main import run_node

LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

# (name, default, description, low, high): the procedure's parameters, mm
# unless stated; defaults are the paper's.
PROCEDURE_PARAMETERS = (
    ('d1_mm', 2.0, 'Nominal depth D1 of the first cut, mm.', 0.5, 4.0),
    ('d2_mm', 2.74, 'Nominal final depth D2, mm.', 0.5, 4.0),
    ('sigma_p_mm', 0.25, 'Standard deviation of the perturbation P, mm.', 0.0, 1.0),
    ('theta1_mm', 0.06, 'Uncertainty threshold of Model 1 on the predicted std, mm.', 0.0, 1.0),
    ('theta2_mm', 0.06, 'Uncertainty threshold of Model 2 on the predicted std, mm.', 0.0, 1.0),
    ('delta_mm', 0.2, 'Depth tolerance delta of the final depth, mm.', 0.01, 1.0),
)


class Orchestrator(Node):
    """The cell controller of the two-step procedure."""

    def __init__(self) -> None:
        super().__init__('orchestrator')
        for name, default, description, low, high in PROCEDURE_PARAMETERS:
            self.declare_parameter(
                name, default,
                ParameterDescriptor(
                    description=description,
                    floating_point_range=[FloatingPointRange(from_value=low, to_value=high)]))
        self.declare_parameter(
            'initial_dataset_size', 43,
            ParameterDescriptor(
                description='Cuts inspected for every model before it starts predicting.',
                integer_range=[IntegerRange(from_value=2, to_value=10000)]))
        self.declare_parameter(
            'min_feature_subset', 20,
            ParameterDescriptor(
                description='Fewest features the models select.',
                integer_range=[IntegerRange(from_value=1, to_value=1000)]))
        self.declare_parameter(
            'evaluation_mode', True,
            ParameterDescriptor(
                description='Measure every cut for evaluation (never used in decisions).'))
        self.declare_parameter(
            'journal_path', '',
            ParameterDescriptor(
                description='File of the campaign journal written before each cut '
                            '(empty: no journal).',
                read_only=True))

        self._state = CellState(state=CellState.IDLE, state_name='IDLE')
        self._state_publisher = self.create_publisher(CellState, '~/state', LATCHED_QOS)
        self._hole_records = self.create_publisher(HoleRecord, '~/hole_records', 10)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(CutFeatures, 'feature_extractor/features', self._on_features, 10)
        self._action_clients = {
            'master_move': ActionClient(self, MoveToHole, 'master_robot/move_to_hole'),
            'slave_move': ActionClient(self, MoveToHole, 'slave_robot/move_to_hole'),
            'clamp': ActionClient(self, Clamp, 'master_robot/clamp'),
            'pivot': ActionClient(self, SetPivot, 'master_robot/set_pivot'),
            'cut': ActionClient(self, Countersink, 'spindle_drive/countersink'),
            'inspect': ActionClient(self, Inspect, 'inspector/inspect'),
        }
        self._predict = self.create_client(GprPredict, 'gpr/predict')
        self._train = self.create_client(GprTrain, 'gpr/train')
        self.create_service(StartCampaign, '~/start', self._on_start)
        self.create_service(Trigger, '~/pause', self._on_not_running)
        self.create_service(Trigger, '~/resume', self._on_not_running)
        self.create_service(Trigger, '~/abort', self._on_not_running)
        self._publish_state()
        self.create_timer(1.0, self._publish_diagnostics)

    def _publish_state(self) -> None:
        self._state.header.stamp = self.get_clock().now().to_msg()
        self._state_publisher.publish(self._state)

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [DiagnosticStatus(
            level=DiagnosticStatus.OK, name=self.get_fully_qualified_name(),
            message=self._state.state_name, hardware_id='cell')]
        self._diagnostics.publish(array)

    def _on_features(self, features: CutFeatures) -> None:
        del features  # the state machine (issue #7) consumes them

    def _on_start(
            self, request: StartCampaign.Request,
            response: StartCampaign.Response) -> StartCampaign.Response:
        response.success = False
        response.message = 'the campaign state machine is not implemented yet (issue #7)'
        return response

    def _on_not_running(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = False
        response.message = f'no campaign is running (state {self._state.state_name})'
        return response


def main(args: list[str] | None = None) -> None:
    run_node(Orchestrator, args)
