"""What people do with a mesh besides making it: pictures, a report, toolpaths, sample clouds."""
