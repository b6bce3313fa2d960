<?xml version="1.0" encoding="UTF-8"?>
<!-- How to rebuild the FMI 3.0 binary from sources/ (FMI 3.0 section 2.5.1).
     All sources and headers, FMI headers and the LVCA kernel included, sit flat
     in sources/. The kernel must be compiled without FMA contraction and without
     fast-math (e.g. gcc -ffp-contract=off), or its results may differ from the
     Python library's in the last bits. -->
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="LVCA" description="LVCA filter, FMI 3.0 Co-Simulation">
    <SourceFileSet language="C99" compilerOptions="-ffp-contract=off">
      <SourceFile name="fmi3Functions.c"/>
      <SourceFile name="instance.c"/>
      <SourceFile name="model.c"/>
      <SourceFile name="lvca_kernel.c"/>
      <SourceFile name="lvca_safe.c"/>
      <SourceFile name="lvca_obstacles.c"/>
    </SourceFileSet>
    <Library name="m" external="true" description="C maths library (sqrt, cos, sin); part of the C runtime on Windows"/>
  </BuildConfiguration>
</fmiBuildDescription>
