"""From simulation to a real-time loop: a driver interface, a UDP plant server, timing, replay.

- :mod:`pidac.rt.driver`: the :class:`Driver` protocol an arm implements (``read``, ``write``,
  ``close``) and the safe-stop policy (:class:`SafeStopPolicy`, :class:`Supervisor`);
- :mod:`pidac.rt.packet`: the versioned binary packet format (sequence numbers, timestamps, CRC);
- :mod:`pidac.rt.timing`: absolute-deadline sleeping, SCHED_FIFO and CPU pinning where allowed;
- :mod:`pidac.rt.loop`: the real-time loop over any driver and its per-sample log;
- :mod:`pidac.rt.server` / :mod:`pidac.rt.udp`: the plant server and the client's UDP driver;
- :mod:`pidac.rt.link`: link-fault emulation (loss, delay, duplicates, reordering);
- :mod:`pidac.rt.client`: ``pidac control``; :mod:`pidac.rt.report`: summary.json and figures;
- :mod:`pidac.rt.replay`: a run's log replayed offline through the controller, bit for bit.
"""
from .driver import Driver, SafeStopPolicy, Supervisor

__all__ = ["Driver", "SafeStopPolicy", "Supervisor"]
