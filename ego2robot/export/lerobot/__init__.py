"""The LeRobot v3.0 dataset writer (no lerobot import): :mod:`~ego2robot.export.lerobot.layout`
(the files, features and settings), :mod:`~ego2robot.export.lerobot.tables` (Parquet),
:mod:`~ego2robot.export.lerobot.video` (mp4), :mod:`~ego2robot.export.lerobot.stats`
(statistics) and :mod:`~ego2robot.export.lerobot.writer` (``write_dataset``)."""
