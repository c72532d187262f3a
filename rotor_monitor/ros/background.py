"""
A node that listens in the background of a program: own context, own thread, no signals.

The demo's diagnostics listener and the bag recorder run inside programs that own
Ctrl-C and may or may not have called ``rclpy.init()``.  :class:`BackgroundNode` gives
each a context of its own on a given DDS domain (without signal handlers: the program
decides what Ctrl-C does), a node and a single-threaded executor spun in a daemon thread
until :meth:`BackgroundNode.stop`.
"""

from __future__ import annotations

import threading
from typing import Callable, Optional

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


class BackgroundNode:
    """
    A node in a context of its own, spun in a daemon thread.

    Create the subscriptions on :attr:`node`, then :meth:`start`.

    Parameters
    ----------
    node_name : str
        Name of the node.
    domain_id : int
        DDS domain.
    period_s : float
        Longest wait of one executor pass [s] (how soon :meth:`stop` is noticed).
    each_pass : callable, optional
        Called before each executor pass, in the spinning thread (e.g. to subscribe to
        topics whose publishers appeared).

    """

    def __init__(self, node_name: str, domain_id: int, period_s: float = 0.05,
                 each_pass: Optional[Callable[[], None]] = None) -> None:
        """Create the context, the node and the executor (not spinning yet)."""
        self.period_s = period_s
        self.each_pass = each_pass
        self.context = Context()
        # No signal handlers: Ctrl-C belongs to the orchestrating program.
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node: Node = rclpy.create_node(node_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        #: Set by :meth:`stop`; callbacks still running may check it.
        self.stopping = threading.Event()
        self._thread = threading.Thread(target=self._spin, name=f'{node_name}_spin',
                                        daemon=True)

    def start(self) -> None:
        """Start spinning in the background thread."""
        self._thread.start()

    def _spin(self) -> None:
        while not self.stopping.is_set() and self.context.ok():
            if self.each_pass is not None:
                self.each_pass()
            self.executor.spin_once(timeout_sec=self.period_s)

    def stop(self, timeout: Optional[float] = 5.0) -> None:
        """Stop spinning: wait up to ``timeout`` s for the current pass to end."""
        self.stopping.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def close(self, timeout: Optional[float] = 5.0) -> None:
        """Stop spinning, destroy the node and shut the context down."""
        self.stop(timeout)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
