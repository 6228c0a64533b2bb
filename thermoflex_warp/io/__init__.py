"""Files in and out: results and their table of arrays (results.py), checkpoints, ParaView fields,
figures, progress, atomic writes."""
