"""The closed loop: interaction episodes, learning by orbiting an object, reports, Rerun and live views."""
