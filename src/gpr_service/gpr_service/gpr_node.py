"""gpr: Gaussian-process models of the two cuts, served to the graph.

Interfaces (relative to the node's namespace):

- services ``~/predict`` (cell_msgs/GprPredict), ``~/train`` (GprTrain),
  ``~/info`` (GprInfo) and ``~/reset`` (GprReset), each naming its model;
- ``~/<model>/status`` (cell_msgs/GprStatus, latched) for every model of
  ``model_names``.

Every failure is answered with ``success = false`` and a message, never an
exception out of the node. Fitting comes with the model library (issue #5);
until then a model stays untrained: Predict says so and Train refuses.
"""

from __future__ import annotations

import rclpy
from cell_msgs.msg import GprStatus
from cell_msgs.srv import GprInfo, GprPredict, GprReset, GprTrain
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Gpr(Node):
    """Hosts the named GPR models."""

    def __init__(self) -> None:
        super().__init__('gpr')
        self.declare_parameter(
            'model_names', ['model1', 'model2'],
            ParameterDescriptor(description='Names of the models this node hosts.', read_only=True))
        self.declare_parameter(
            'data_dir', '',
            ParameterDescriptor(
                description='Directory where every model\'s dataset and fit are kept '
                            '(empty: nothing is persisted).',
                read_only=True))
        self.declare_parameter(
            'min_feature_subset', 20,
            ParameterDescriptor(
                description='Fewest features the ARD selection keeps.',
                integer_range=[IntegerRange(from_value=1, to_value=1000)]))

        self._status: dict[str, GprStatus] = {}
        self._status_publishers = {}
        for name in self.get_parameter('model_names').value:
            self._status[name] = GprStatus(model_name=name, message='not trained')
            publisher = self.create_publisher(GprStatus, f'~/{name}/status', LATCHED_QOS)
            self._status_publishers[name] = publisher
            publisher.publish(self._status[name])
        self.create_service(GprPredict, '~/predict', self._on_predict)
        self.create_service(GprTrain, '~/train', self._on_train)
        self.create_service(GprInfo, '~/info', self._on_info)
        self.create_service(GprReset, '~/reset', self._on_reset)

    def _unknown(self, name: str) -> str | None:
        if name in self._status:
            return None
        return f'unknown model {name!r} (this node hosts {sorted(self._status)})'

    def _on_predict(
            self, request: GprPredict.Request, response: GprPredict.Response) -> GprPredict.Response:
        error = self._unknown(request.model_name)
        response.success = False
        response.message = error or f'model {request.model_name!r} has not been trained yet'
        return response

    def _on_train(self, request: GprTrain.Request, response: GprTrain.Response) -> GprTrain.Response:
        error = self._unknown(request.model_name)
        response.success = False
        response.message = error or 'training is not implemented yet (issue #5)'
        return response

    def _on_info(self, request: GprInfo.Request, response: GprInfo.Response) -> GprInfo.Response:
        if request.model_name:
            error = self._unknown(request.model_name)
            if error:
                response.success = False
                response.message = error
                return response
            response.models = [self._status[request.model_name]]
        else:
            response.models = list(self._status.values())
        response.success = True
        return response

    def _on_reset(self, request: GprReset.Request, response: GprReset.Response) -> GprReset.Response:
        error = self._unknown(request.model_name)
        if error:
            response.success = False
            response.message = error
            return response
        self._status[request.model_name] = GprStatus(
            model_name=request.model_name, message='not trained')
        self._status_publishers[request.model_name].publish(self._status[request.model_name])
        response.success = True
        return response


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = Gpr()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
