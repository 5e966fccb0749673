"""Rerun recordings (.rrd): the value palette (`palette`), a run's writer with its default
blueprint (`writer`), reading a run back offline (`reader`), and the viewer on 127.0.0.1
(`viewer`). The lab's use of `rerun.chunk` stays in here."""
