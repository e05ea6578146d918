// Errors from VTK's readers and filters as voxlens errors: VTK reports them through observers
// and would otherwise print them to stderr.
#pragma once

#include "Payload.h"

#include <vtkAlgorithm.h>
#include <vtkCallbackCommand.h>
#include <vtkCommand.h>
#include <vtkObject.h>
#include <vtkSmartPointer.h>

#include <string>

namespace voxlens::ingest_internal {

/// Collects the first error a VTK algorithm reports instead of letting it print to stderr.
struct VtkErrorCatcher {
  std::string message;
  vtkSmartPointer<vtkCallbackCommand> command = vtkSmartPointer<vtkCallbackCommand>::New();

  explicit VtkErrorCatcher(vtkObject* watched) {
    command->SetClientData(this);
    command->SetCallback([](vtkObject*, unsigned long, void* self, void* text) {
      auto* catcher = static_cast<VtkErrorCatcher*>(self);
      if (catcher->message.empty() && text) catcher->message = static_cast<const char*>(text);
    });
    watched->AddObserver(vtkCommand::ErrorEvent, command);
    watched->AddObserver(vtkCommand::WarningEvent, command);
  }
};

/// First line of a VTK message, without VTK's "ERROR: In file, line N" prefix.
inline std::string shortVtkMessage(const std::string& message) {
  std::string text = message;
  const auto tail = text.find("): ");
  if (tail != std::string::npos) text = text.substr(tail + 3);
  const auto newline = text.find('\n');
  return trim(newline == std::string::npos ? text : text.substr(0, newline));
}

/// Runs a VTK algorithm; the first error or warning it reports becomes "<what>: <doing>: <message>".
inline void updateOrThrow(const std::string& what, const std::string& doing, vtkAlgorithm* algorithm) {
  VtkErrorCatcher errors(algorithm);
  algorithm->Update();
  if (!errors.message.empty()) throw errorAbout(what, doing + ": " + shortVtkMessage(errors.message));
}

}  // namespace voxlens::ingest_internal
