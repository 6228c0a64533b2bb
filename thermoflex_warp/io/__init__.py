"""Files in and out: results and their table of arrays (results.py), rounds of files committed by a
manifest (rounds.py), checkpoints, the output folder's check and lock (lock.py), ParaView fields,
figures, progress, atomic writes."""
