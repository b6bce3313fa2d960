<?xml version="1.0" encoding="UTF-8"?>
<!-- How to rebuild the FMI 3.0 binary from sources/ (FMI 3.0 section 2.5.1).
     All sources and headers, FMI headers included, sit flat in sources/. -->
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="KinematicLag" description="KinematicLag plant, FMI 3.0 Co-Simulation">
    <SourceFileSet language="C99">
      <SourceFile name="fmi3Functions.c"/>
      <SourceFile name="instance.c"/>
      <SourceFile name="model.c"/>
    </SourceFileSet>
    <Library name="m" external="true" description="C maths library (cos, sin, ceil); part of the C runtime on Windows"/>
  </BuildConfiguration>
</fmiBuildDescription>
