"""What the tests share, none of it a test itself.

:mod:`.wait` waits for a condition (the one way the suite polls), :mod:`.missions` builds
missions in local ENU metres, :mod:`.server` runs the app (in a thread or as `gcs serve`)
and a fake flight runner, :mod:`.browser` drives headless Chromium against `gcs serve`,
:mod:`.flight` reads a flight's tick log.
"""
