"""The object library tried in the station: checks that need a whole rig, not just the objects.

Modules: rest (an object dropped on the table comes to rest, upright and unsunk), grasps
(scripted grasps drawn as the paper's data collection drew them, tallied by family and material),
sheet (a labelled contact sheet of the objects through the front camera).

These sit above `station`, `scenario` and `grasp` in the dependency order, and `objects` below
them: the station loads objects, so the objects package never imports the station.
"""
