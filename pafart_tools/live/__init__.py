"""Live robots and live views over the Foxglove WebSocket protocol: ``bridge`` records a
running robot into a log, ``serve`` shows a replay in Foxglove as it learns, ``publish``
plays a log as a robot would."""
