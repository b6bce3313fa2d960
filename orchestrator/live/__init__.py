"""Live runs: people drive robots from operator stations, against the wall clock.

- :mod:`.board`: the one object the server's thread and the master's thread share.
"""
