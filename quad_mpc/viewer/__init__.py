"""The live view of a run in Foxglove: what is drawn (``scene``), as which Foxglove messages
(``messages``), and the shipped layouts (``layouts``). ROS-free; ``viewer_node`` serves it."""
