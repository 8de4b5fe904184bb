"""The counters one mock vehicle keeps, shared by its link, mission server and autopilot.

A dict whose missing keys read as 0, so each part counts with ``stats[key] += 1``.
"""

from __future__ import annotations


class Stats(dict):
    """Counters; missing keys read as 0, keys also read as attributes (``v.stats.uploads_accepted``).

    Link: ``datagrams_in``, ``msgs_in``, ``msgs_out``, ``dropped_in`` / ``dropped_out`` (loss faults),
    ``duplicated_in`` / ``duplicated_out``, ``delayed_in`` / ``delayed_out``, ``ignored_while_silent``,
    ``suppressed_while_silent``, ``unsigned_rejected``, ``bad_signature``, ``ignored_mavlink2`` (a
    MAVLink 1 vehicle), ``bad_data``, ``send_errors``, ``heartbeats_sent``.
    Upload: ``uploads_started``, ``uploads_accepted``, ``uploads_failed``, ``items_received``,
    ``legacy_items``, ``requests_sent``, ``rerequests``, ``invalid_sequence``, ``denied``,
    ``out_of_sequence_ignored`` (PX4), ``items_without_transfer``, ``acks_sent_<RESULT>``.
    Download: ``downloads_started``, ``items_sent``, ``acks_received``, ``downloads_acked``.
    Other: ``clears``, ``commands``, ``command_<id>``, ``timesync_answered``, ``reboots``, ``went_silent``,
    ``handler_errors``.
    """

    def __missing__(self, key: str) -> int:
        return 0

    def __getattr__(self, key: str) -> int:
        if key.startswith("_"):
            raise AttributeError(key)
        return self[key]
