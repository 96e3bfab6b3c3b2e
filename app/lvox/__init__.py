"""lvox: global-illumination rendering of CT scans."""
