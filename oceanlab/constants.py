"""Values shared across oceanlab: the paper's protocol and the glider's default band."""

DEFAULT_LEADS = 10  # frames ahead a forecast reaches
FIRST_INIT = 10  # the first init (last observed frame) the benchmark, the missions and the app use
END_FRAME = 180  # the last frame a mission's glider may reach
DEFAULT_TMIN = 17.0  # degC, low edge of the glider's temperature band
DEFAULT_TMAX = 17.5  # degC, high edge of the glider's temperature band
