"""Traffic on the field bridge (ch. 4): vehicle streams, the side-view counting camera, the
counting pipeline and the large-vehicle events."""
